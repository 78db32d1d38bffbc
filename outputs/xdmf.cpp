#include "outputs/xdmf.hpp"

#include <hdf5_hl.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <numeric>

#include "outputs/h5.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;
using h5::check;
using h5::check_id;

namespace {

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string dims_text(const std::vector<std::size_t>& dims) {
  std::string s;
  for (std::size_t d : dims) {
    if (!s.empty()) s += ' ';
    s += std::to_string(d);
  }
  return s;
}

/// XDMF NumberType and Precision of a stored variable type.
std::pair<const char*, int> xdmf_number(Variable::Type t) {
  switch (t) {
    case Variable::Type::f64: return {"Float", 8};
    case Variable::Type::u8: return {"UChar", 1};
    case Variable::Type::u32: return {"UInt", 4};
    case Variable::Type::i32: return {"Int", 4};
  }
  return {"Float", 8};
}

/// The sidecar's text, written to `path` in pieces of about 1 MB as it is formed: one
/// string of the whole text page-faulted several MB of fresh memory (a workspace study's
/// sidecar is 4 MB). The file is removed unless close() succeeds.
class TextSink {
 public:
  explicit TextSink(const fs::path& path) : path_(path), out_(path, std::ios::binary | std::ios::trunc) {
    if (!out_) throw OutputError("cannot write '" + path_.string() + "'");
    text_.reserve(kChunk + 65536);
  }
  TextSink(const TextSink&) = delete;
  TextSink& operator=(const TextSink&) = delete;
  ~TextSink() {
    if (closed_) return;
    out_.close();
    std::error_code ec;
    fs::remove(path_, ec);
  }
  /// The text not yet written; append to it, then call flush_if_full().
  std::string& text() { return text_; }
  void flush_if_full() {
    if (text_.size() >= kChunk) flush();
  }
  void close() {
    flush();
    out_.close();
    if (!out_) throw OutputError("cannot write '" + path_.string() + "'");
    closed_ = true;
  }

 private:
  void flush() {
    out_.write(text_.data(), static_cast<std::streamsize>(text_.size()));
    if (!out_) throw OutputError("cannot write '" + path_.string() + "'");
    text_.clear();
  }
  static constexpr std::size_t kChunk = std::size_t{1} << 20;
  fs::path path_;
  std::ofstream out_;
  std::string text_;
  bool closed_ = false;
};

std::string strip_partial(std::string name) {
  const std::string suffix = ".partial";
  if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
    name.resize(name.size() - suffix.size());
  return name;
}

std::vector<std::size_t> axis_dims(const StudySchema& s) {
  std::vector<std::size_t> d;
  for (const auto& a : s.axes) d.push_back(a.values.size());
  return d;
}

/// Writes (or reuses) the int32 connectivity dataset [axes..., sample] into `file`.
void write_connectivity_dataset(const fs::path& file, const StudySchema& s, const std::string& sample_dim,
                                std::size_t K) {
  auto guard = h5::lock();
  const std::string at = h5::where(file.string(), kConnectivityName);
  h5::File f(check_id(H5Fopen(file.c_str(), H5F_ACC_RDWR, h5::file_access(at)), "opening for writing", at));
  std::vector<hsize_t> dims, chunk;
  for (std::size_t i = 0; i < s.axes.size(); ++i) {
    dims.push_back(s.axes[i].values.size());
    chunk.push_back(i + 1 == s.axes.size() ? dims.back() : 1);
  }
  dims.push_back(K);
  chunk.push_back(K);
  if (h5::link_exists(f, kConnectivityName, at)) {
    h5::Dataset ds(check_id(H5Dopen2(f, kConnectivityName, H5P_DEFAULT), "opening", at));
    if (h5::dataset_dims(ds, at) != dims)
      throw OutputError(at + " exists with other dimensions than the shapes; delete it and rerun");
    return;
  }
  h5::PropList dcpl = h5::make_plist(H5P_DATASET_CREATE, at);
  check(H5Pset_attr_creation_order(dcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED), "creation order", at);
  check(H5Pset_chunk(dcpl, static_cast<int>(chunk.size()), chunk.data()), "setting the chunk shape", at);
  check(H5Pset_shuffle(dcpl), "enabling shuffle", at);
  check(H5Pset_deflate(dcpl, 4), "enabling deflate", at);
  h5::Dataspace space = h5::make_space(dims, at);
  h5::Dataset ds(check_id(H5Dcreate2(f, kConnectivityName, H5T_STD_I32LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                          "creating", at));
  h5::write_attribute(ds, "long_name",
                      std::string("XDMF polyline connectivity: node indices of each point's shape samples"), at);
  std::vector<std::string> scale_names;
  for (const auto& a : s.axes) scale_names.push_back(a.name);
  scale_names.push_back(sample_dim);
  for (std::size_t i = 0; i < scale_names.size(); ++i) {
    h5::Dataset scale(check_id(H5Dopen2(f, scale_names[i].c_str(), H5P_DEFAULT), "opening a scale", at));
    check(H5DSattach_scale(ds, scale, static_cast<unsigned>(i)), "attaching a dimension scale", at);
  }
  const std::size_t row_len = s.row_length();
  std::vector<std::int32_t> row(row_len * K);
  std::vector<hsize_t> lead(dims.begin(), dims.end() - 2);
  for (std::size_t r = 0; r < s.row_count(); ++r) {
    for (std::size_t i = 0; i < row.size(); ++i) row[i] = static_cast<std::int32_t>(r * row_len * K + i);
    std::vector<hsize_t> start(dims.size(), 0), count = dims;
    std::size_t flat = r;
    for (std::size_t i = lead.size(); i-- > 0;) {
      start[i] = flat % lead[i];
      flat /= lead[i];
      count[i] = 1;
    }
    h5::Dataspace fspace(check_id(H5Dget_space(ds), "getting a dataspace", at));
    check(H5Sselect_hyperslab(fspace, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr), "selecting", at);
    h5::Dataspace mspace = h5::make_space({row.size()}, at);
    check(H5Dwrite(ds, H5T_NATIVE_INT32, mspace, fspace, H5P_DEFAULT, row.data()), "writing", at);
  }
  ds.close(at);
  f.close(at);
}

}  // namespace

fs::path xdmf_path_for(const fs::path& h5_path) {
  fs::path p = h5_path.parent_path() / strip_partial(h5_path.filename().string());
  p.replace_extension(".xmf");
  return p;
}

XdmfResult write_xdmf(const fs::path& h5_path, const XdmfOptions& options, const fs::path& xmf_path) {
  const StudySchema s = read_schema(h5_path);
  XdmfResult result;
  result.xmf = xmf_path.empty() ? xdmf_path_for(h5_path) : xmf_path;

  const auto shapes = std::find_if(s.variables.begin(), s.variables.end(),
                                   [&](const Variable& v) { return v.name == options.shapes_variable; });
  if (shapes == s.variables.end()) {
    std::string names;
    for (const auto& v : s.variables) names += (names.empty() ? "" : ", ") + v.name;
    throw OutputError("'" + h5_path.string() + "' has no shapes variable '" + options.shapes_variable +
                      "' for the XDMF sidecar; variables: " + names);
  }
  if (shapes->trailing.size() != 2 || s.trailing_dim(shapes->trailing[1]).length() != 3 ||
      shapes->type != Variable::Type::f64)
    throw OutputError("'" + h5_path.string() + "' variable '" + shapes->name +
                      "' must be f64 [axes..., sample, xyz] with xyz of length 3 for the XDMF sidecar");
  const std::string sample_dim = shapes->trailing[0];
  const std::size_t N = s.point_count();
  const std::size_t K = s.trailing_dim(sample_dim).length();
  result.elements = N;
  result.nodes_per_element = K;

  std::string ref = options.h5_reference;
  if (ref.empty()) {
    const fs::path final_h5 = h5_path.parent_path() / strip_partial(h5_path.filename().string());
    const fs::path xmf_dir = fs::absolute(result.xmf).parent_path();
    ref = fs::absolute(final_h5).parent_path() == xmf_dir ? final_h5.filename().string()
                                                          : fs::relative(fs::absolute(final_h5), xmf_dir).string();
  }
  ref = xml_escape(ref);

  using C = XdmfOptions::Connectivity;
  result.connectivity_in_h5 = options.connectivity == C::in_h5 ||
                              (options.connectivity == C::automatic && N * K > options.inline_limit);
  if (result.connectivity_in_h5) write_connectivity_dataset(h5_path, s, sample_dim, K);

  const std::vector<std::size_t> adims = axis_dims(s);
  // Each inline axis attribute's values, formatted once (snprintf per point was most of
  // the sidecar's time) and then repeated per point.
  const bool inline_axes = options.axis_attributes && N <= options.inline_limit;
  std::vector<std::vector<std::string>> axis_text(inline_axes ? s.axes.size() : 0);
  for (std::size_t ai = 0; ai < axis_text.size(); ++ai) {
    for (std::size_t v = 0; v < adims[ai]; ++v) {
      char buf[32];
      std::snprintf(buf, sizeof buf, " %.17g", s.axes[ai].values[v]);
      axis_text[ai].emplace_back(buf);
    }
  }
  fs::path tmp = result.xmf;
  tmp += ".tmp";
  TextSink sink(tmp);  // in pieces: a string of the whole text grew, copied and page-faulted MBs
  std::string& x = sink.text();
  x += "<?xml version=\"1.0\" ?>\n";
  x += "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n";
  x += "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n";
  x += "  <Domain>\n";
  x += "    <Grid Name=\"" + xml_escape(shapes->name) + "\" GridType=\"Uniform\">\n";
  x += "      <Topology TopologyType=\"Polyline\" NumberOfElements=\"" + std::to_string(N) +
       "\" NodesPerElement=\"" + std::to_string(K) + "\">\n";
  if (result.connectivity_in_h5) {
    std::vector<std::size_t> cdims = adims;
    cdims.push_back(K);
    x += "        <DataItem Dimensions=\"" + dims_text(cdims) +
         "\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">" + ref + ":/" + kConnectivityName + "</DataItem>\n";
  } else {
    x += "        <DataItem Dimensions=\"" + std::to_string(N) + " " + std::to_string(K) +
         "\" NumberType=\"Int\" Precision=\"4\" Format=\"XML\">\n";
    // Node indices by std::to_chars (the same digits as std::to_string), into the text
    // directly: per number a std::string was 17 % of a workspace study's run.
    char buf[24];
    for (std::size_t p = 0; p < N; ++p) {
      x += "         ";
      for (std::size_t k = 0; k < K; ++k) {
        buf[0] = ' ';
        const std::to_chars_result r = std::to_chars(buf + 1, buf + sizeof buf, p * K + k);
        x.append(buf, r.ptr);
      }
      x += '\n';
      sink.flush_if_full();
    }
    x += "        </DataItem>\n";
  }
  x += "      </Topology>\n";
  std::vector<std::size_t> gdims = adims;
  gdims.push_back(K);
  gdims.push_back(3);
  x += "      <Geometry GeometryType=\"XYZ\">\n";
  x += "        <DataItem Dimensions=\"" + dims_text(gdims) + "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" +
       ref + ":/" + xml_escape(shapes->name) + "</DataItem>\n";
  x += "      </Geometry>\n";

  for (const auto& name : options.cell_variables) {
    const auto v = std::find_if(s.variables.begin(), s.variables.end(), [&](const Variable& w) { return w.name == name; });
    if (v == s.variables.end()) {
      result.skipped.push_back(name + ": not in the file");
      continue;
    }
    const char* kind = nullptr;
    std::vector<std::size_t> vdims = adims;
    if (v->trailing.empty()) {
      kind = "Scalar";
    } else if (v->trailing.size() == 1 && s.trailing_dim(v->trailing[0]).length() == 3) {
      kind = "Vector";
      vdims.push_back(3);
    } else {
      result.skipped.push_back(name + ": neither a scalar nor an xyz vector per point");
      continue;
    }
    const auto [number, precision] = xdmf_number(v->type);
    x += "      <Attribute Name=\"" + xml_escape(name) + "\" AttributeType=\"" + kind + "\" Center=\"Cell\">\n";
    x += "        <DataItem Dimensions=\"" + dims_text(vdims) + "\" NumberType=\"" + number + "\" Precision=\"" +
         std::to_string(precision) + "\" Format=\"HDF\">" + ref + ":/" + xml_escape(name) + "</DataItem>\n";
    x += "      </Attribute>\n";
    result.attributes.push_back(name);
  }
  if (options.axis_attributes) {
    for (std::size_t ai = 0; ai < s.axes.size(); ++ai) {
      const Axis& a = s.axes[ai];
      if (N > options.inline_limit) {
        result.skipped.push_back(a.name + ": more than inline_limit points for an inline axis attribute");
        continue;
      }
      // Stride of axis ai in C order: product of the later axes' sizes.
      std::size_t stride = 1;
      for (std::size_t j = ai + 1; j < s.axes.size(); ++j) stride *= adims[j];
      x += "      <Attribute Name=\"" + xml_escape(a.name) + "\" AttributeType=\"Scalar\" Center=\"Cell\">\n";
      x += "        <DataItem Dimensions=\"" + dims_text(adims) +
           "\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">\n         ";
      const std::vector<std::string>& text = axis_text[ai];
      for (std::size_t p = 0; p < N; ++p) {
        x += text[(p / stride) % adims[ai]];
        if (p % 16 == 15 && p + 1 < N) {
          x += "\n         ";
          sink.flush_if_full();
        }
      }
      x += "\n        </DataItem>\n";
      x += "      </Attribute>\n";
      result.attributes.push_back(a.name);
    }
  }
  x += "    </Grid>\n";
  x += "  </Domain>\n";
  x += "</Xdmf>\n";
  sink.close();
  std::error_code ec;
  fs::rename(tmp, result.xmf, ec);
  if (ec) throw OutputError("cannot rename '" + tmp.string() + "' to '" + result.xmf.string() + "': " + ec.message());
  return result;
}

}  // namespace vcmap::out
