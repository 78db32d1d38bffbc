// The study writer: layout, round trip in C++, and what h5py, xarray (netcdf4 and
// h5netcdf engines) and ncdump make of the file (docs/hdf5-layout.md).
#include <cstring>
#include <thread>

#include "h5_test_support.hpp"
#include "outputs/info.hpp"

namespace vcmap::out {
namespace {

using namespace testing;

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

/// Expected full arrays of the synthetic study with rows `skip` unwritten.
ArrayData expected(const StudySchema& s, const std::string& name, const std::set<std::size_t>& skip) {
  const std::size_t vi = s.variable_index(name);
  const std::size_t per_row = s.row_length() * s.values_per_point(s.variables[vi]);
  ArrayData out;
  out.values.assign(s.row_count() * per_row, fill_value(s.variables[vi].type));
  RowBuffer buf(s);
  for (std::size_t r = 0; r < s.row_count(); ++r) {
    if (skip.count(r)) continue;
    fill_row(s, r, buf);
    const ConstBuffer view = buf.views()[vi];
    for (std::size_t i = 0; i < per_row; ++i) {
      double v = 0;
      switch (view.type) {
        case Variable::Type::f64: v = static_cast<const double*>(view.data)[i]; break;
        case Variable::Type::u8: v = static_cast<const std::uint8_t*>(view.data)[i]; break;
        case Variable::Type::u32: v = static_cast<const std::uint32_t*>(view.data)[i]; break;
        case Variable::Type::i32: v = static_cast<const std::int32_t*>(view.data)[i]; break;
      }
      out.values[r * per_row + i] = v;
    }
  }
  return out;
}

TEST(H5Writer, RoundTripInCpp) {
  TempDir dir;
  const StudySchema s = synthetic_schema();
  const std::set<std::size_t> skip{4, 9};
  const fs::path path = dir / "study.h5";
  {
    StudyWriter w = write_rows(path, s, skip);
    EXPECT_TRUE(fs::exists(dir / "study.h5.partial"));
    EXPECT_FALSE(fs::exists(path));
    EXPECT_EQ(w.rows_done(), 10u);
    EXPECT_EQ(w.missing_rows(), (std::vector<std::size_t>{4, 9}));
    EXPECT_EQ(w.finalize({{"end_time", std::string("2024-01-01T00:00:00Z")}}, /*allow_incomplete=*/true), path);
  }
  EXPECT_FALSE(fs::exists(dir / "study.h5.partial"));

  for (const auto& v : s.variables) {
    SCOPED_TRACE(v.name);
    const ArrayData got = read_variable(path, v.name);
    const ArrayData want = expected(s, v.name, skip);
    EXPECT_EQ(got.type, v.type);
    std::vector<std::size_t> shape{4, 3, 5};
    std::vector<std::string> dims{"delta1", "tip_force_y", "theta1"};
    for (const auto& t : v.trailing) {
      shape.push_back(s.trailing_dim(t).length());
      dims.push_back(t);
    }
    EXPECT_EQ(got.shape, shape);
    EXPECT_EQ(got.dims, dims);
    ASSERT_EQ(got.values.size(), want.values.size());
    for (std::size_t i = 0; i < got.values.size(); ++i)
      ASSERT_TRUE(same_bits(got.values[i], want.values[i])) << "value " << i << ": " << got.values[i] << " vs " << want.values[i];
  }
  // Unwritten rows read back as fill values: NaN for floats, 255 for the uint8 status.
  const ArrayData tip = read_variable(path, "tip_position");
  for (std::size_t i = 4 * 15; i < 5 * 15; ++i) EXPECT_TRUE(std::isnan(tip.values[i]));
  const ArrayData status = read_variable(path, "status");
  for (std::size_t i = 9 * 5; i < 10 * 5; ++i) EXPECT_EQ(status.values[i], 255.0);

  const ArrayData done = read_variable(path, kDoneName);
  EXPECT_EQ(done.shape, (std::vector<std::size_t>{4, 3}));
  EXPECT_EQ(done.dims, (std::vector<std::string>{"delta1", "tip_force_y"}));
  for (std::size_t r = 0; r < 12; ++r) EXPECT_EQ(done.values[r], skip.count(r) ? 0.0 : 1.0) << r;

  // The schema reads back as written.
  const StudySchema back = read_schema(path);
  ASSERT_EQ(back.axes.size(), 3u);
  EXPECT_EQ(back.axes[2].values, s.axes[2].values);
  EXPECT_EQ(back.axes[1].units, "N");
  ASSERT_EQ(back.trailing.size(), 3u);
  EXPECT_EQ(back.trailing[0].labels, (std::vector<std::string>{"x", "y", "z"}));
  EXPECT_EQ(back.trailing[1].coords, s.trailing[1].coords);
  EXPECT_EQ(back.trailing[2].length(), 3u);
  ASSERT_EQ(back.variables.size(), s.variables.size());
  for (std::size_t i = 0; i < s.variables.size(); ++i) {
    EXPECT_EQ(back.variables[i].name, s.variables[i].name);
    EXPECT_EQ(back.variables[i].trailing, s.variables[i].trailing);
    EXPECT_EQ(back.variables[i].extra_attrs, s.variables[i].extra_attrs);
  }
  const AttrValue* config = find_attribute(back.attributes, "config_yaml");
  ASSERT_NE(config, nullptr);
  EXPECT_EQ(std::get<std::string>(*config), synthetic_config());
  EXPECT_EQ(std::get<std::string>(*find_attribute(back.attributes, "end_time")), "2024-01-01T00:00:00Z");

  // Row-wise reading gives the same values.
  RowReader reader(path, "shape");
  EXPECT_EQ(reader.row_count(), 12u);
  const ArrayData row7 = reader.row(7);
  EXPECT_EQ(row7.shape, (std::vector<std::size_t>{5, kSamples, 3}));
  const ArrayData shape = read_variable(path, "shape");
  for (std::size_t i = 0; i < row7.values.size(); ++i)
    ASSERT_TRUE(same_bits(row7.values[i], shape.values[7 * row7.values.size() + i]));
}

/// Checks with h5py and xarray (both engines) against expectations written by the test.
const char* kReadersScript = R"PY(
import sys, os, importlib.util
import numpy as np, h5py
path, exp = sys.argv[1], sys.argv[2]
errors = []
def check(cond, msg):
    if not cond:
        errors.append(msg)
def s(v):
    return v.decode() if isinstance(v, bytes) else str(v)

tip_exp = np.fromfile(os.path.join(exp, "tip.f64"), dtype="<f8").reshape(4, 3, 5, 3)
status_exp = np.fromfile(os.path.join(exp, "status.u8"), dtype="u1").reshape(4, 3, 5)
config_exp = open(os.path.join(exp, "config.yaml"), encoding="utf-8").read()
done_exp = np.ones((4, 3), dtype="u1"); done_exp[1, 1] = 0; done_exp[3, 0] = 0

with h5py.File(path, "r") as f:
    tip = f["tip_position"]
    check(np.array_equal(tip[...], tip_exp, equal_nan=True), "h5py: tip_position values")
    check(tip.chunks == (1, 1, 5, 3), "h5py: chunks %s" % (tip.chunks,))
    check(tip.compression == "gzip" and tip.compression_opts == 4 and tip.shuffle, "h5py: filters")
    check(np.isnan(tip.fillvalue), "h5py: fill value %r" % tip.fillvalue)
    check(np.isnan(tip.attrs["_FillValue"]) and tip.attrs["_FillValue"].dtype == np.float64, "h5py: _FillValue")
    check(s(tip.attrs["units"]) == "m", "h5py: units")
    check([d[0].name for d in tip.dims] == ["/delta1", "/tip_force_y", "/theta1", "/xyz"], "h5py: dims")
    st = f["status"]
    check(st.dtype == np.uint8 and st.fillvalue == 255, "h5py: status dtype/fill")
    check(st.attrs["flag_values"].dtype == np.uint8 and list(st.attrs["flag_values"]) == [0, 1, 2], "h5py: flag_values")
    check(s(st.attrs["flag_meanings"]) == "converged max_iterations diverged", "h5py: flag_meanings")
    check(np.array_equal(f["done"][...], done_exp), "h5py: done %s" % f["done"][...])
    check(s(f.attrs["config_yaml"]) == config_exp, "h5py: config_yaml")
    a = f.attrs.get_id("config_yaml")
    check(a.get_type().get_cset() == h5py.h5t.CSET_UTF8 and not a.get_type().is_variable_str(), "h5py: string attr type")
    check(a.get_space().get_simple_extent_type() == h5py.h5s.SCALAR, "h5py: string attr scalar")
    check(f["iterations"].dtype == np.int32, "h5py: iterations dtype")
    check(f["/"].id.get_create_plist().get_link_creation_order() != 0, "h5py: link creation order")
    check(list(f["/"].keys())[:7] == ["delta1", "tip_force_y", "theta1", "xyz", "sample", "rod", "status"], "h5py: link order %s" % list(f.keys()))

import xarray as xr
engines = ["netcdf4", "h5netcdf"]
tested = []
for engine in engines:
    if importlib.util.find_spec("netCDF4" if engine == "netcdf4" else "h5netcdf") is None:
        print("skipping engine", engine, "(module missing)")
        continue
    tested.append(engine)
    with xr.open_dataset(path, engine=engine) as ds:
        e = engine + ": "
        check(list(ds.data_vars)[:4] == ["status", "iterations", "tip_position", "tip_discrepancy"],
              e + "variable order %s" % list(ds.data_vars))
        check(ds.tip_position.dims == ("delta1", "tip_force_y", "theta1", "xyz"), e + "dims %s" % (ds.tip_position.dims,))
        check(ds.shape.dims == ("delta1", "tip_force_y", "theta1", "sample", "xyz"), e + "shape dims")
        check(ds.rod_displacement.dims[-1] == "rod" and "rod" not in ds.variables, e + "rod dimension without variable")
        check(np.allclose(ds.delta1.values, [0.3, 0.6, 0.9, 1.2]), e + "delta1 values")
        check(ds.delta1.attrs.get("units") == "rad" and ds.tip_force_y.attrs.get("units") == "N", e + "axis units")
        check(ds.delta1.attrs.get("long_name") == "bending angle of segment 1", e + "long_name")
        check(list(ds.xyz.values) == ["x", "y", "z"], e + "xyz labels %s" % ds.xyz.values)
        check(np.allclose(ds.sample.values, np.linspace(0, 1, 6)) and ds.sample.attrs.get("units") == "1", e + "sample coord")
        check(ds.tip_position.attrs.get("units") == "m", e + "variable units")
        check(np.array_equal(ds.tip_position.values, tip_exp, equal_nan=True), e + "tip values")
        check(bool(ds.tip_position.isel(delta1=1, tip_force_y=1).isnull().all()), e + "unwritten row reads NaN")
        z = ds.tip_position.sel(xyz="z", tip_force_y=0.0, method=None)
        check(z.dims == ("delta1", "theta1"), e + "sel xyz=z")
        st = ds.status.values
        done = np.broadcast_to(done_exp[:, :, None], st.shape).astype(bool)
        check(np.array_equal(st[done], status_exp[done]), e + "status values")
        check(bool(np.isnan(st[~done]).all()), e + "unwritten status masked by _FillValue")
        check(ds.attrs.get("config_yaml") == config_exp, e + "config_yaml")
        check(ds.attrs.get("title") == "synthetic vcmap study", e + "title")
        check(ds.done.dims == ("delta1", "tip_force_y") and int(ds.done.sum()) == 10, e + "done")
        ok = ds.tip_discrepancy.where(ds.status == 0)
        check(int(ok.notnull().sum()) == int(((status_exp == 0) & done).sum()), e + "masking by status")
print("engines tested:", tested)
if errors:
    print("\n".join(errors))
    sys.exit(1)
print("ok")
)PY";

TEST(H5Writer, ReadersSeeCoordinatesUnitsAndNaN) {
  TempDir dir;
  const StudySchema s = synthetic_schema();
  const std::set<std::size_t> skip{4, 9};
  const fs::path path = dir / "study.h5";
  // Deflated (as `--deflate 4`): the readers must read the compressed layout; the default
  // (shuffle only) is read in the other tests.
  WriterOptions deflated;
  deflated.deflate_level = 4;
  write_rows(path, s, skip, deflated).finalize({}, true);

  const ArrayData tip = expected(s, "tip_position", skip);
  std::ofstream(dir / "tip.f64", std::ios::binary)
      .write(reinterpret_cast<const char*>(tip.values.data()), static_cast<std::streamsize>(tip.values.size() * 8));
  std::vector<std::uint8_t> status;
  for (double v : expected(s, "status", skip).values) status.push_back(static_cast<std::uint8_t>(v));
  std::ofstream(dir / "status.u8", std::ios::binary)
      .write(reinterpret_cast<const char*>(status.data()), static_cast<std::streamsize>(status.size()));
  std::ofstream(dir / "config.yaml", std::ios::binary) << synthetic_config();

  const CommandResult r = run_python(dir, "check_readers.py", kReadersScript, quote(path.string()) + " " + quote(dir.path().string()));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("netcdf4"), std::string::npos) << r.output;
}

TEST(H5Writer, NcdumpReadsHeader) {
  TempDir dir;
  const fs::path path = dir / "study.h5";
  write_rows(path, synthetic_schema(), {3}).finalize({}, true);
  const CommandResult r = run_command("ncdump -h " + quote(path.string()));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("double tip_position(delta1, tip_force_y, theta1, xyz)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("double shape(delta1, tip_force_y, theta1, sample, xyz)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ubyte status(delta1, tip_force_y, theta1)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("rod = 3"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("string xyz(xyz)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(":flag_meanings = \"converged max_iterations diverged\""), std::string::npos) << r.output;
  const CommandResult data = run_command("ncdump -v done " + quote(path.string()));
  ASSERT_EQ(data.exit_code, 0) << data.output;
  EXPECT_NE(data.output.find("1, 1, 1,\n  0, 1, 1,"), std::string::npos) << data.output;
}

TEST(H5Writer, RefusesToOverwriteWithoutForce) {
  TempDir dir;
  const StudySchema s = synthetic_schema(false);
  const fs::path path = dir / "study.h5";
  write_rows(path, s).finalize();
  const auto before = read_dataset_bytes(path, "tip_position");
  try {
    StudyWriter::create(path, s);
    FAIL() << "overwrote an existing file";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find("refusing to overwrite"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_dataset_bytes(path, "tip_position"), before);

  // An interrupted run's .partial is not silently discarded either.
  const fs::path other = dir / "other.h5";
  write_rows(other, s, {1}).close();
  EXPECT_THROW(StudyWriter::create(other, s), OutputError);

  // With force: the old file stays until the new one is finalized, then is replaced.
  WriterOptions force;
  force.force = true;
  StudyWriter w = StudyWriter::create(path, s, force);
  EXPECT_EQ(read_dataset_bytes(path, "tip_position"), before);
  RowBuffer buf(s);
  for (std::size_t r = 0; r < s.row_count(); ++r) w.write_row(r, buf);  // all fill values
  w.finalize();
  EXPECT_NE(read_dataset_bytes(path, "tip_position"), before);
  EXPECT_FALSE(fs::exists(partial_path_for(path)));
}

TEST(H5Writer, FinalizeRefusesMissingRows) {
  TempDir dir;
  const fs::path path = dir / "study.h5";
  StudyWriter w = write_rows(path, synthetic_schema(false), {2, 5});
  try {
    w.finalize();
    FAIL();
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find("2 of 12 rows are not written (first: row 2)"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(partial_path_for(path)));
  EXPECT_FALSE(fs::exists(path));
}

TEST(H5Writer, ErrorsNameFileAndDataset) {
  TempDir dir;
  const StudySchema s = synthetic_schema(false);
  const fs::path path = dir / "study.h5";
  StudyWriter w = StudyWriter::create(path, s);
  std::vector<double> too_short(3);
  std::vector<ConstBuffer> views = RowBuffer(s).views();
  views[s.variable_index("tip_position")] = ConstBuffer(std::span<const double>(too_short));
  try {
    w.write_row(0, views);
    FAIL();
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find("'tip_position' holds 3 f64 values; expected 15 f64"), std::string::npos) << e.what();
  }
  EXPECT_THROW(w.write_row(12, RowBuffer(s)), OutputError);
  w.finalize({}, true);

  try {
    read_variable(path, "tip_positon");
    FAIL();
  } catch (const OutputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no dataset 'tip_positon'"), std::string::npos) << m;
    EXPECT_NE(m.find("tip_position"), std::string::npos) << m;
    EXPECT_NE(m.find(path.string()), std::string::npos) << m;
  }
  // An HDF5 failure carries the HDF5 error stack and the file name.
  const fs::path junk = dir / "junk.h5";
  std::ofstream(junk) << "not an HDF5 file";
  try {
    read_schema(junk);
    FAIL();
  } catch (const H5Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(junk.string()), std::string::npos) << m;
    EXPECT_NE(m.find("H5Fopen"), std::string::npos) << m;
  }
}

TEST(H5Writer, RejectsBadSchemas) {
  auto expect_bad = [](StudySchema s, const std::string& needle) {
    try {
      s.validate();
      ADD_FAILURE() << "accepted a schema that should fail with: " << needle;
    } catch (const OutputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  StudySchema s = synthetic_schema(false);
  s.variables[1].name = "status";
  expect_bad(s, "'status' is already used");
  s = synthetic_schema(false);
  s.variables[2].trailing = {"xyzw"};
  expect_bad(s, "no trailing dimension 'xyzw'");
  s = synthetic_schema(false);
  s.variables[2].trailing = {"xyz", "xyz"};
  expect_bad(s, "uses dimension 'xyz' twice");
  s = synthetic_schema(false);
  s.axes[0].values[1] = std::numeric_limits<double>::infinity();
  expect_bad(s, "axis 'delta1' value 1 is not finite");
  s = synthetic_schema(false);
  s.variables[0].name = "done";
  expect_bad(s, "'done' is already used");
  s = synthetic_schema(false);
  s.trailing[0].size = 4;
  expect_bad(s, "has size 4 but 3 labels");
}

TEST(H5Writer, LargeConfigAttribute) {
  TempDir dir;
  std::string big;
  while (big.size() < 200 * 1024) big += "# a long comment line to make the config over 64 KiB: θ\n";
  const StudySchema s = synthetic_schema(false, synthetic_config(big));
  const fs::path path = dir / "study.h5";
  write_rows(path, s).finalize();
  const StudySchema back = read_schema(path);
  EXPECT_EQ(std::get<std::string>(*find_attribute(back.attributes, "config_yaml")), synthetic_config(big));
}

TEST(H5Writer, FlushPutsDoneMarksAfterData) {
  TempDir dir;
  const StudySchema s = synthetic_schema(false);
  const fs::path path = dir / "study.h5";
  WriterOptions o;
  o.flush_every_rows = 2;
  o.flush_interval = std::chrono::hours(1);
  StudyWriter w = StudyWriter::create(path, s, o);
  RowBuffer buf(s);
  for (std::size_t r = 0; r < 5; ++r) {
    fill_row(s, r, buf);
    w.write_row(r, buf);
  }
  // Another process sees the file as of the last flush (after row 4): 4 rows done, with
  // their data; row 5 is not marked yet.
  const char* script = R"PY(
import sys, h5py, numpy as np
with h5py.File(sys.argv[1], "r") as f:
    done = f["done"][...].ravel()
    tip = f["tip_position"][...]
    print("done", int(done.sum()), list(done[:6]))
    for r in np.flatnonzero(done):
        st = f["status"][...].reshape(12, 5)[r]
        assert (st != 255).all(), "row %d marked done without its data" % r
)PY";
  const CommandResult r = run_python(dir, "peek.py", script, quote(partial_path_for(path).string()));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("done 4 [1, 1, 1, 1, 0, 0]"), std::string::npos) << r.output;
  w.flush();
  EXPECT_EQ(read_state(path).rows_done, 5u);
}

TEST(H5Writer, SingleAxisStudy) {
  TempDir dir;
  StudySchema s;
  s.axes.push_back({"tip_force_y", {-1.0, 0.0, 1.0, 2.0}, "N", "tip force"});
  s.variables.push_back({"tip_discrepancy", Variable::Type::f64, {}, "m", "", {}});
  s.attributes = {{"title", std::string("one axis")}};
  const fs::path path = dir / "one.h5";
  StudyWriter w = StudyWriter::create(path, s);
  EXPECT_EQ(w.row_count(), 1u);
  const std::vector<double> row{1, 2, 3, 4};
  const ConstBuffer b{std::span<const double>(row)};
  w.write_row(0, std::span<const ConstBuffer>(&b, 1));
  w.finalize();
  EXPECT_EQ(read_variable(path, "tip_discrepancy").values, row);
  EXPECT_EQ(read_variable(path, kDoneName).values, std::vector<double>{1.0});
  EXPECT_EQ(read_state(path).rows_done, 1u);
  const CommandResult r = run_command("ncdump -h " + quote(path.string()));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

/// Rows compressed off the writing thread (encode_row, the engine's workers) and written
/// as raw chunks give files whose every dataset equals the write_row path's, for each
/// filter combination, with unwritten rows still reading as fill values; a u8 and an i32
/// variable cover the one-byte (no shuffle) and integer cases.
TEST(H5Writer, EncodedRowsEqualWriteRow) {
  TempDir dir;
  const StudySchema s = synthetic_schema();
  struct Filters {
    bool shuffle;
    int level;
  };
  for (const Filters f : {Filters{true, 4}, Filters{true, 0}, Filters{false, 6}, Filters{false, 0}, Filters{true, 9}}) {
    WriterOptions o;
    o.shuffle = f.shuffle;
    o.deflate_level = f.level;
    const std::string tag = std::to_string(f.shuffle) + "_" + std::to_string(f.level);
    const fs::path a = dir / ("plain_" + tag + ".h5"), b = dir / ("encoded_" + tag + ".h5");
    const std::set<std::size_t> skip = {2, 5};
    write_rows(a, s, skip, o).finalize({}, true);
    StudyWriter w = StudyWriter::create(b, s, o);
    RowBuffer buf(s);
    std::vector<std::vector<unsigned char>> chunks;
    std::vector<unsigned char> scratch;
    for (std::size_t r = 0; r < w.row_count(); ++r) {
      if (skip.count(r)) continue;
      fill_row(s, r, buf);
      const std::vector<ConstBuffer> views = buf.views();
      StudyWriter::encode_row(s, o, std::span<const ConstBuffer>(views), &chunks, &scratch);
      ASSERT_EQ(chunks.size(), s.variables.size());
      w.write_encoded_row(r, chunks);
    }
    w.finalize({}, true);
    for (const Variable& v : s.variables) {
      const ArrayData x = read_variable(a, v.name), y = read_variable(b, v.name);
      ASSERT_EQ(x.shape, y.shape) << v.name;
      ASSERT_EQ(x.values.size(), y.values.size()) << v.name;
      EXPECT_EQ(std::memcmp(x.values.data(), y.values.data(), 8 * x.values.size()), 0) << v.name << " " << tag;
    }
    EXPECT_EQ(read_variable(a, kDoneName).values, read_variable(b, kDoneName).values) << tag;
    EXPECT_EQ(read_state(b).rows_done, w.row_count() - skip.size());
  }
  // A buffer of the wrong size is refused before anything is written.
  std::vector<ConstBuffer> bad;
  std::vector<std::vector<unsigned char>> chunks;
  std::vector<unsigned char> scratch;
  EXPECT_THROW(StudyWriter::encode_row(s, WriterOptions{}, std::span<const ConstBuffer>(bad), &chunks, &scratch),
               OutputError);
}

TEST(H5Writer, DrivenByADedicatedThread) {
  TempDir dir;
  const StudySchema s = synthetic_schema();
  const fs::path a = dir / "a.h5", b = dir / "b.h5";
  write_rows(b, s).finalize();
  std::thread writer([&] { write_rows(a, s).finalize(); });
  // Meanwhile this thread reads another file through the same library.
  for (int i = 0; i < 20; ++i) EXPECT_EQ(read_info(b).rows_done, 12u);
  writer.join();
  for (const auto& name : dataset_names(b)) EXPECT_EQ(read_dataset_bytes(a, name), read_dataset_bytes(b, name)) << name;
}

}  // namespace
}  // namespace vcmap::out
