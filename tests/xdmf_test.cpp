// The XDMF sidecar: every HDF5 reference names an existing dataset with the stated
// dimensions and number type, the topology counts match the grid, inline data is right.
#include "h5_test_support.hpp"
#include "outputs/xdmf.hpp"

#include <fstream>
#include <iterator>
#include <string>

namespace vcmap::out {
namespace {

using namespace testing;

/// Parses the .xmf with python's xml module and checks it against the .h5 with h5py.
const char* kCheckXdmf = R"PY(
import sys, os, xml.etree.ElementTree as ET
import numpy as np, h5py
xmf, expect_ref = sys.argv[1], sys.argv[2]
errors = []
def check(c, m):
    if not c: errors.append(m)
root = ET.parse(xmf).getroot()
grids = root.findall("./Domain/Grid")
check(len(grids) == 1 and grids[0].get("GridType") == "Uniform", "one Uniform grid")
g = grids[0]
types = {"Float": {8: "f8", 4: "f4"}, "Int": {4: "i4"}, "UInt": {4: "u4"}, "UChar": {1: "u1"}}
h5file = None
def dims(item):
    return tuple(int(d) for d in item.get("Dimensions").split())
def resolve(item):
    global h5file
    name, path = item.text.strip().split(":", 1)
    check(name == expect_ref, "reference %s, expected %s" % (name, expect_ref))
    full = os.path.join(os.path.dirname(xmf), name)
    h5file = full
    with h5py.File(full, "r") as f:
        check(path in f, "dataset %s missing" % path)
        ds = f[path]
        check(ds.shape == dims(item), "%s: XML dims %s, dataset %s" % (path, dims(item), ds.shape))
        want = types[item.get("NumberType")][int(item.get("Precision"))]
        check(ds.dtype == np.dtype(want).newbyteorder("<"), "%s: type %s vs %s" % (path, ds.dtype, want))
        return ds[...]
topo = g.find("Topology")
N, K = int(topo.get("NumberOfElements")), int(topo.get("NodesPerElement"))
check(topo.get("TopologyType") == "Polyline", "polyline")
conn_item = topo.find("DataItem")
check(conn_item.get("NumberType") == "Int" and conn_item.get("Precision") == "4", "int32 connectivity")
if conn_item.get("Format") == "HDF":
    conn = resolve(conn_item)
else:
    conn = np.array(conn_item.text.split(), dtype=np.int64)
    check(dims(conn_item) == (N, K), "inline connectivity dims %s" % (dims(conn_item),))
check(conn.size == N * K and np.array_equal(conn.ravel(), np.arange(N * K)), "connectivity is 0..N*K-1")
geo = g.find("Geometry")
check(geo.get("GeometryType") == "XYZ", "XYZ geometry")
shape = resolve(geo.find("DataItem"))
check(shape.shape[-2:] == (K, 3) and int(np.prod(shape.shape[:-2])) == N, "geometry %s vs N=%d K=%d" % (shape.shape, N, K))
names = []
with h5py.File(h5file, "r") as f:
    axes = f.attrs["grid_axes"]
    axes = (axes.decode() if isinstance(axes, bytes) else str(axes)).split()
    grid_shape = tuple(f[a].size for a in axes)
    check(int(np.prod(grid_shape)) == N, "N equals the number of grid points")
    for a in g.findall("Attribute"):
        check(a.get("Center") == "Cell", "cell attribute")
        item = a.find("DataItem")
        name = a.get("Name")
        names.append(name)
        if item.get("Format") == "HDF":
            v = resolve(item)
            per = 3 if a.get("AttributeType") == "Vector" else 1
            check(v.size == N * per, "%s: %d values for %d cells" % (name, v.size, N))
        else:
            v = np.array(item.text.split(), dtype=float).reshape(dims(item))
            check(v.shape == grid_shape, "%s inline dims" % name)
            i = axes.index(name)
            want = np.broadcast_to(f[name][...].reshape([-1 if j == i else 1 for j in range(len(axes))]), grid_shape)
            check(np.array_equal(v, want), "%s inline values" % name)
print("attributes", " ".join(names))
if errors:
    print("\n".join(errors)); sys.exit(1)
print("ok", N, K)
)PY";

TEST(XdmfSidecar, DimensionsMatchDatasets) {
  TempDir dir;
  const fs::path path = dir / "study.h5";
  write_rows(path, synthetic_schema(), {2}).finalize({}, true);
  XdmfOptions o;
  o.cell_variables = {"tip_discrepancy", "status", "tip_position", "missing_var", "shape"};
  const XdmfResult r = write_xdmf(path, o);
  EXPECT_EQ(r.xmf, dir / "study.xmf");
  EXPECT_EQ(r.elements, 60u);
  EXPECT_EQ(r.nodes_per_element, kSamples);
  EXPECT_FALSE(r.connectivity_in_h5);
  EXPECT_EQ(r.attributes,
            (std::vector<std::string>{"tip_discrepancy", "status", "tip_position", "delta1", "tip_force_y", "theta1"}));
  ASSERT_EQ(r.skipped.size(), 2u);
  EXPECT_EQ(r.skipped[0], "missing_var: not in the file");
  const CommandResult py = run_python(dir, "check_xdmf.py", kCheckXdmf, quote(r.xmf.string()) + " study.h5");
  EXPECT_EQ(py.exit_code, 0) << py.output;
  EXPECT_NE(py.output.find("ok 60 6"), std::string::npos) << py.output;
}

TEST(XdmfSidecar, ConnectivityInTheH5FileKeepsNetcdfReadable) {
  TempDir dir;
  const fs::path path = dir / "study.h5";
  write_rows(path, synthetic_schema()).finalize();
  const auto before = dataset_names(path);
  XdmfOptions o;
  o.connectivity = XdmfOptions::Connectivity::in_h5;
  const XdmfResult r = write_xdmf(path, o);
  EXPECT_TRUE(r.connectivity_in_h5);
  const ArrayData conn = read_variable(path, kConnectivityName);
  EXPECT_EQ(conn.shape, (std::vector<std::size_t>{4, 3, 5, kSamples}));
  EXPECT_EQ(conn.dims, (std::vector<std::string>{"delta1", "tip_force_y", "theta1", "sample"}));
  for (std::size_t i = 0; i < conn.values.size(); ++i) ASSERT_EQ(conn.values[i], static_cast<double>(i));
  // Not a study variable: the schema (and so resume and info) ignore it.
  EXPECT_EQ(read_schema(path).variables.size(), synthetic_schema().variables.size());
  write_xdmf(path, o);  // a second run reuses the dataset
  EXPECT_EQ(dataset_names(path).size(), before.size() + 1);

  const CommandResult py = run_python(dir, "check_xdmf.py", kCheckXdmf, quote(r.xmf.string()) + " study.h5");
  EXPECT_EQ(py.exit_code, 0) << py.output;
  const CommandResult nc = run_command("ncdump -h " + quote(path.string()));
  EXPECT_EQ(nc.exit_code, 0) << nc.output;
  EXPECT_NE(nc.output.find("int polyline_connectivity(delta1, tip_force_y, theta1, sample)"), std::string::npos);
}

TEST(XdmfSidecar, WrittenDuringTheRunReferencesTheFinalName) {
  TempDir dir;
  const fs::path path = dir / "study.h5";
  StudyWriter w = write_rows(path, synthetic_schema(), {0});
  w.flush();
  const XdmfResult r = write_xdmf(w.partial_path());
  EXPECT_EQ(r.xmf, dir / "study.xmf");
  RowBuffer buf(w.schema());
  fill_row(w.schema(), 0, buf);
  w.write_row(0, buf);
  w.finalize();
  const CommandResult py = run_python(dir, "check_xdmf.py", kCheckXdmf, quote(r.xmf.string()) + " study.h5");
  EXPECT_EQ(py.exit_code, 0) << py.output;
}

TEST(XdmfSidecar, AFullDiskEndsWithAMessageAndKeepsThePreviousSidecar) {
  // The sidecar is written in pieces to study.xmf.tmp, then renamed. A write error (here
  // the temporary file is /dev/full: ENOSPC) must name the file, remove the temporary and
  // leave an existing sidecar as it was.
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  TempDir dir;
  const fs::path path = dir / "study.h5";
  write_rows(path, synthetic_schema(), {2}).finalize({}, true);
  const fs::path xmf = dir / "study.xmf", tmp = dir / "study.xmf.tmp";
  { std::ofstream(xmf) << "previous sidecar"; }
  fs::create_symlink("/dev/full", tmp);
  try {
    write_xdmf(path);
    FAIL() << "no error on a full disk";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot write '" + tmp.string() + "'"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(fs::symlink_status(tmp))) << "the temporary is removed";
  std::ifstream in(xmf);
  const std::string kept((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(kept, "previous sidecar");
  // And with space again, the sidecar is written.
  const XdmfResult r = write_xdmf(path);
  EXPECT_EQ(r.xmf, xmf);
  EXPECT_GT(fs::file_size(xmf), 1000u);
}

TEST(XdmfSidecar, NeedsAShapesVariable) {
  TempDir dir;
  const fs::path path = dir / "tips.h5";
  write_rows(path, synthetic_schema(false)).finalize();
  try {
    write_xdmf(path);
    FAIL();
  } catch (const OutputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no shapes variable 'shape'"), std::string::npos) << m;
    EXPECT_NE(m.find("tip_position"), std::string::npos) << m;
  }
  XdmfOptions o;
  o.shapes_variable = "tip_position";  // [xyz] only: not [sample, xyz]
  EXPECT_THROW(write_xdmf(path, o), OutputError);
  EXPECT_FALSE(fs::exists(dir / "tips.xmf"));
}

}  // namespace
}  // namespace vcmap::out
