// The workspace-volume estimators of `vcmap summarize` (outputs/summary.hpp,
// docs/model.md §14): voxel occupancy of FK tip sets, cell counts of IK target grids.
#include <algorithm>
#include <cmath>
#include <limits>

#include "outputs/summary.hpp"

namespace vcmap::out {

namespace {

/// An open-addressing set of packed voxel keys (21 bits per coordinate): deterministic,
/// and several times faster than std::unordered_set for the 26-neighbour lookups.
class VoxelSet {
 public:
  explicit VoxelSet(std::size_t expected) {
    std::size_t n = 16;
    while (n < 2 * expected + 16) n *= 2;  // grows when more than half full
    slots_.assign(n, kEmpty);
  }
  bool insert(std::uint64_t key) {
    if (2 * (size_ + 1) > slots_.size()) grow();  // load factor <= 1/2
    for (std::size_t i = slot(key);; i = (i + 1) & (slots_.size() - 1)) {
      if (slots_[i] == key) return false;
      if (slots_[i] == kEmpty) {
        slots_[i] = key;
        ++size_;
        return true;
      }
    }
  }
  bool contains(std::uint64_t key) const {
    for (std::size_t i = slot(key);; i = (i + 1) & (slots_.size() - 1)) {
      if (slots_[i] == key) return true;
      if (slots_[i] == kEmpty) return false;
    }
  }
  std::size_t size() const { return size_; }
  template <class F>
  void for_each(F&& f) const {
    for (std::uint64_t k : slots_)
      if (k != kEmpty) f(k);
  }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
  void grow() {
    std::vector<std::uint64_t> old(2 * slots_.size(), kEmpty);
    old.swap(slots_);
    size_ = 0;
    for (std::uint64_t k : old)
      if (k != kEmpty) insert(k);
  }
  std::size_t slot(std::uint64_t key) const {
    std::uint64_t z = key + 0x9e3779b97f4a7c15ull;  // splitmix64 finaliser
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return static_cast<std::size_t>(z ^ (z >> 31)) & (slots_.size() - 1);
  }
  std::vector<std::uint64_t> slots_;
  std::size_t size_ = 0;
};

constexpr std::uint64_t kBits = 21, kMask = (std::uint64_t{1} << kBits) - 1;

std::uint64_t pack(std::uint64_t i, std::uint64_t j, std::uint64_t k) { return (i << 2 * kBits) | (j << kBits) | k; }

/// The key of the neighbour (di, dj, dk) in {-1, 0, 1}^3; indices never reach 0 or kMask
/// (a margin of one voxel on each side), so no wrap-around.
std::uint64_t neighbour(std::uint64_t key, int di, int dj, int dk) {
  const auto i = static_cast<std::int64_t>(key >> 2 * kBits) + di;
  const auto j = static_cast<std::int64_t>((key >> kBits) & kMask) + dj;
  const auto k = static_cast<std::int64_t>(key & kMask) + dk;
  return pack(static_cast<std::uint64_t>(i), static_cast<std::uint64_t>(j), static_cast<std::uint64_t>(k));
}

bool valid(const Eigen::Vector3d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }

/// The largest Chebyshev tip distance between grid neighbours along each axis of size >= 2.
std::vector<double> neighbour_spacing(const std::vector<Eigen::Vector3d>& tips, const std::vector<std::size_t>& shape) {
  std::vector<double> d;
  std::size_t stride = 1;
  for (std::size_t a = shape.size(); a-- > 0;) {
    const std::size_t n = shape[a];
    if (n >= 2) {
      double m = 0.0;
      for (std::size_t p = 0; p < tips.size(); ++p) {
        if ((p / stride) % n == n - 1) continue;  // last along this axis
        const Eigen::Vector3d& u = tips[p];
        const Eigen::Vector3d& v = tips[p + stride];
        if (valid(u) && valid(v)) m = std::max(m, (u - v).cwiseAbs().maxCoeff());
      }
      d.push_back(m);
    }
    stride *= n;
  }
  return d;
}

}  // namespace

VolumeEstimate voxel_volume(const std::vector<Eigen::Vector3d>& tips, const std::vector<std::size_t>& shape) {
  VolumeEstimate e;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  std::size_t n_valid = 0;
  for (const auto& p : tips)
    if (valid(p)) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
      ++n_valid;
    }
  if (n_valid == 0) return e;
  const std::vector<double> d = neighbour_spacing(tips, shape);
  double sum = 0.0, max = 0.0;
  for (double x : d) {
    sum += x;
    max = std::max(max, x);
  }
  double h = std::max(max, 0.5 * sum);
  // At most 2^21 - 4 voxels per coordinate (a margin for the shell on each side).
  h = std::max(h, (hi - lo).maxCoeff() / static_cast<double>(kMask - 4));
  if (!(h > 0.0)) return e;  // every sample at one point: a set of measure zero
  e.voxel_size = h;
  VoxelSet occupied(n_valid);
  for (const auto& p : tips) {
    if (!valid(p)) continue;
    const Eigen::Vector3d q = (p - lo) / h;
    occupied.insert(pack(static_cast<std::uint64_t>(q.x()) + 2, static_cast<std::uint64_t>(q.y()) + 2,
                         static_cast<std::uint64_t>(q.z()) + 2));
  }
  VoxelSet shell(occupied.size());
  occupied.for_each([&](std::uint64_t key) {
    bool interior = true;
    for (int di = -1; di <= 1; ++di)
      for (int dj = -1; dj <= 1; ++dj)
        for (int dk = -1; dk <= 1; ++dk) {
          if (!di && !dj && !dk) continue;
          const std::uint64_t nb = neighbour(key, di, dj, dk);
          if (!occupied.contains(nb)) {
            interior = false;
            shell.insert(nb);
          }
        }
    e.interior += interior;
  });
  e.occupied = occupied.size();
  e.boundary = shell.size();
  const double v = h * h * h;
  const double lower = static_cast<double>(e.interior) * v;
  const double upper = static_cast<double>(e.occupied + e.boundary) * v;
  e.volume = 0.5 * (lower + upper);
  e.error = 0.5 * (upper - lower);
  return e;
}

namespace {

/// The grid refined m times along `axis` by linear interpolation (a periodic axis gets its
/// closing cell). A point between two samples is NaN unless both are in the set; a
/// sample itself is copied, so multilinear interpolation keeps every original point.
void refine_axis(std::vector<Eigen::Vector3d>* tips, std::vector<std::size_t>* shape, std::size_t axis, int m,
                 bool periodic) {
  const std::size_t n = (*shape)[axis];
  std::size_t inner = 1, outer = 1;
  for (std::size_t a = axis + 1; a < shape->size(); ++a) inner *= (*shape)[a];
  for (std::size_t a = 0; a < axis; ++a) outer *= (*shape)[a];
  const std::size_t mm = static_cast<std::size_t>(m);
  const std::size_t nr = periodic ? n * mm : (n - 1) * mm + 1;
  const Eigen::Vector3d nan3 = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  std::vector<Eigen::Vector3d> out(outer * nr * inner, nan3);
  for (std::size_t o = 0; o < outer; ++o)
    for (std::size_t j = 0; j < nr; ++j) {
      const std::size_t i0 = j / mm, r = j % mm, i1 = (i0 + 1) % n;
      const double t = static_cast<double>(r) / m;
      for (std::size_t q = 0; q < inner; ++q) {
        const Eigen::Vector3d& a = (*tips)[(o * n + i0) * inner + q];
        Eigen::Vector3d& dst = out[(o * nr + j) * inner + q];
        if (r == 0) dst = a;
        else if (valid(a) && valid((*tips)[(o * n + i1) * inner + q]))
          dst = (1 - t) * a + t * (*tips)[(o * n + i1) * inner + q];
      }
    }
  tips->swap(out);
  (*shape)[axis] = nr;
}

/// The largest Chebyshev second difference of the tips along `axis` (triples in the set).
double second_difference(const std::vector<Eigen::Vector3d>& tips, const std::vector<std::size_t>& shape,
                         std::size_t axis, bool periodic) {
  const std::size_t n = shape[axis];
  std::size_t inner = 1, outer = 1;
  for (std::size_t a = axis + 1; a < shape.size(); ++a) inner *= shape[a];
  for (std::size_t a = 0; a < axis; ++a) outer *= shape[a];
  double d2 = 0.0;
  for (std::size_t o = 0; o < outer; ++o)
    for (std::size_t i = periodic ? 0 : 1; i < (periodic ? n : n - 1); ++i)
      for (std::size_t q = 0; q < inner; ++q) {
        const auto at = [&](std::size_t k) -> const Eigen::Vector3d& { return tips[(o * n + k % n) * inner + q]; };
        const Eigen::Vector3d &a = at(i + n - 1), &b = at(i), &c = at(i + 1);
        if (valid(a) && valid(b) && valid(c)) d2 = std::max(d2, (a - 2 * b + c).cwiseAbs().maxCoeff());
      }
  return d2;
}

}  // namespace

VolumeEstimate refined_voxel_volume(const std::vector<Eigen::Vector3d>& tips, const std::vector<std::size_t>& shape,
                                    const std::vector<bool>& periodic, std::size_t budget) {
  std::size_t axes = 0;
  for (std::size_t n : shape) axes += n >= 2;
  int m = 1;
  if (axes > 0 && !tips.empty()) {
    const double room = static_cast<double>(budget) / static_cast<double>(tips.size());
    m = static_cast<int>(std::floor(std::pow(room, 1.0 / static_cast<double>(axes)) + 1e-9));
    m = std::clamp(m, 1, 8);
  }
  if (m == 1) return voxel_volume(tips, shape);
  double eps = 0.0;
  std::vector<Eigen::Vector3d> fine = tips;
  std::vector<std::size_t> fine_shape = shape;
  for (std::size_t a = 0; a < shape.size(); ++a) {
    if (shape[a] < 2) continue;
    const bool wrap = a < periodic.size() && periodic[a] && shape[a] >= 3;
    if (shape[a] >= 3) eps += second_difference(tips, shape, a, wrap) / 8.0;
    refine_axis(&fine, &fine_shape, a, m, wrap);
  }
  VolumeEstimate e = voxel_volume(fine, fine_shape);
  e.refinement = m;
  e.interpolation_error = eps;
  if (e.voxel_size > 0) e.error += eps * e.error / e.voxel_size;  // eps x area, area ~ (upper - lower) / (2h)
  return e;
}

namespace {

/// Voronoi widths of the points of a sorted coordinate: half the distance to each
/// neighbour, an end point's outer half mirrored from its inner one.
std::vector<double> voronoi_widths(const std::vector<double>& c) {
  const std::size_t n = c.size();
  std::vector<double> w(n, 0.0);
  if (n < 2) return w;
  for (std::size_t i = 0; i < n; ++i) {
    const double left = i > 0 ? std::abs(c[i] - c[i - 1]) : std::abs(c[1] - c[0]);
    const double right = i + 1 < n ? std::abs(c[i + 1] - c[i]) : std::abs(c[n - 1] - c[n - 2]);
    w[i] = 0.5 * (left + right);
  }
  return w;
}

}  // namespace

VolumeEstimate cell_volume(const std::vector<std::uint8_t>& inside, const std::vector<double>& x,
                           const std::vector<double>& y, const std::vector<double>& z) {
  VolumeEstimate e;
  const std::size_t nx = x.size(), ny = y.size(), nz = z.size();
  const std::vector<double> wx = voronoi_widths(x), wy = voronoi_widths(y), wz = voronoi_widths(z);
  auto at = [&](std::size_t i, std::size_t j, std::size_t k) { return inside[(i * ny + j) * nz + k]; };
  double volume = 0.0, error = 0.0;
  for (std::size_t i = 0; i < nx; ++i)
    for (std::size_t j = 0; j < ny; ++j)
      for (std::size_t k = 0; k < nz; ++k) {
        const bool in = at(i, j, k) != 0;
        bool boundary = false;
        for (int di = -1; di <= 1 && !boundary; ++di)
          for (int dj = -1; dj <= 1 && !boundary; ++dj)
            for (int dk = -1; dk <= 1 && !boundary; ++dk) {
              const auto a = static_cast<std::ptrdiff_t>(i) + di, b = static_cast<std::ptrdiff_t>(j) + dj,
                         c = static_cast<std::ptrdiff_t>(k) + dk;
              if (a < 0 || b < 0 || c < 0 || a >= static_cast<std::ptrdiff_t>(nx) ||
                  b >= static_cast<std::ptrdiff_t>(ny) || c >= static_cast<std::ptrdiff_t>(nz))
                continue;  // outside the target grid: not part of the measured box
              boundary = (at(static_cast<std::size_t>(a), static_cast<std::size_t>(b), static_cast<std::size_t>(c)) !=
                          0) != in;
            }
        const double cell = wx[i] * wy[j] * wz[k];
        if (in) {
          volume += cell;
          ++e.occupied;
        }
        if (boundary) {
          error += 0.5 * cell;
          ++e.boundary;
        }
      }
  e.volume = volume;
  e.error = error;
  return e;
}

}  // namespace vcmap::out
