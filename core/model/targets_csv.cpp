#include "core/model/targets_csv.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <sstream>

#include "core/model/robot.hpp"

namespace vcmap {

namespace {

const std::vector<std::string> kRotationColumns = {"r11", "r12", "r13", "r21", "r22",
                                                   "r23", "r31", "r32", "r33"};

/// Splits a line at commas into trimmed fields and the 0-based column where each starts.
void split_fields(const std::string& s, std::vector<std::string>* f, std::vector<std::size_t>* at) {
  f->clear();
  at->clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = s.find(',', start);
    std::string field = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const std::size_t lead = field.find_first_not_of(" \t");
    const std::size_t trail = field.find_last_not_of(" \t");
    at->push_back(start + (lead == std::string::npos ? 0 : lead));
    f->push_back(lead == std::string::npos ? "" : field.substr(lead, trail - lead + 1));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
}

/// Reads the header's column names into `col` (name -> field index); returns whether
/// the nine rotation columns are present.
bool read_header(const std::vector<std::string>& fields, const std::vector<std::size_t>& at,
                 const std::function<std::string(std::size_t)>& where, std::map<std::string, int>* col) {
  for (int k = 0; k < static_cast<int>(fields.size()); ++k) {
    const std::string& name = fields[k];
    const bool known = name == "x" || name == "y" || name == "z" ||
                       std::find(kRotationColumns.begin(), kRotationColumns.end(), name) != kRotationColumns.end();
    if (!known) {
      throw InputError(where(at[k]) + ": unknown column \"" + name +
                       "\" in the header (expected x, y, z [m] and optionally r11..r33)");
    }
    if (col->count(name)) throw InputError(where(at[k]) + ": column \"" + name + "\" appears twice");
    (*col)[name] = k;
  }
  for (const char* need : {"x", "y", "z"}) {
    if (!col->count(need)) {
      throw InputError(where(0) + ": the header has no column \"" + std::string(need) +
                       "\" (expected a header row such as x,y,z)");
    }
  }
  int nr = 0;
  for (const auto& r : kRotationColumns) nr += static_cast<int>(col->count(r));
  if (nr != 0 && nr != 9) {
    throw InputError(where(0) + ": the header has " + std::to_string(nr) +
                     " of the nine rotation columns r11..r33: give all or none");
  }
  return nr == 9;
}

}  // namespace

std::vector<Pose> parse_targets_csv(std::istream& in, const std::string& source_name, bool* has_rotation) {
  std::map<std::string, int> col;  // column name -> field index
  std::vector<Pose> out;
  std::string line;
  int lineno = 0;
  int nfields = 0;
  const std::function<std::string(std::size_t)> where = [&](std::size_t c) {
    return source_name + ":" + std::to_string(lineno) + ":" + std::to_string(c + 1);
  };
  std::vector<std::string> fields;
  std::vector<std::size_t> at;
  bool header = false;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    split_fields(line, &fields, &at);
    if (!header) {
      header = true;
      nfields = static_cast<int>(fields.size());
      *has_rotation = read_header(fields, at, where, &col);
      continue;
    }
    if (static_cast<int>(fields.size()) != nfields) {
      throw InputError(where(at.back()) + ": " + std::to_string(fields.size()) + " field(s), the header has " +
                       std::to_string(nfields));
    }
    auto number = [&](const std::string& name) {
      const int k = col.at(name);
      const std::string& t = fields[k];
      char* end = nullptr;
      const double v = t.empty() ? NAN : std::strtod(t.c_str(), &end);
      if (t.empty() || end != t.c_str() + t.size() || !std::isfinite(v)) {
        throw InputError(where(at[k]) + ": field \"" + name + "\": \"" + t +
                         "\" is not a finite number (values are SI: m, no unit suffixes)");
      }
      return v;
    };
    Pose P;
    P.p = Eigen::Vector3d(number("x"), number("y"), number("z"));
    if (*has_rotation) {
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) P.R(a, b) = number(kRotationColumns[3 * a + b]);
      double dev;
      if (!is_rotation(P.R, &dev)) {
        std::ostringstream os;
        os << where(at[col.at("r11")]) << ": r11..r33 is not a rotation matrix (max |R^T R - I| = " << dev
           << ", det = " << P.R.determinant() << ")";
        throw InputError(os.str());
      }
    }
    out.push_back(P);
  }
  if (!header) throw InputError(source_name + ": empty file: expected a header row x,y,z and target rows");
  if (out.empty()) throw InputError(source_name + ": no targets after the header");
  return out;
}

}  // namespace vcmap
