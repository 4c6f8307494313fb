// M-I calibration of a Gough-Stewart platform with Ceres Solver, written as
// a careful user would: it reads hexcal's robot file (TOML) and measurement
// file (CSV), has one auto-differentiated residual block per leg and pose,
// fixes the frame convention as hexcal does (A1 fixed, A2 on the line
// A1 A2, A3 in the plane A1 A2 A3; the same for B1, B2, B3), and solves
// with dense normal Cholesky. Prints the identified parameters as
// `name,value` (mm, deg) and the solve time on stderr.
//
// Build: g++ -O2 -std=c++17 m1.cc -I/usr/include/eigen3 -lceres -lglog -o m1
// Usage: m1 ROBOT.toml DATA.csv [THREADS]

#include <ceres/ceres.h>
#include <toml++/toml.h>

#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

constexpr double kDeg = M_PI / 180.0;

// R = Rz(a[0]) Ry(a[1]) Rx(a[2]), row-major, angles in radians.
template <typename T>
void Euler(const T* a, T* r) {
  using std::cos;
  using std::sin;
  const T cz = cos(a[0]), sz = sin(a[0]), cy = cos(a[1]), sy = sin(a[1]),
          cx = cos(a[2]), sx = sin(a[2]);
  r[0] = cz * cy;
  r[1] = cz * sy * sx - sz * cx;
  r[2] = cz * sy * cx + sz * sx;
  r[3] = sz * cy;
  r[4] = sz * sy * sx + cz * cx;
  r[5] = sz * sy * cx - cz * sx;
  r[6] = -sy;
  r[7] = cy * sx;
  r[8] = cy * cx;
}

template <typename T, typename U>
void MatVec(const T* m, const U* v, T* out) {
  for (int i = 0; i < 3; ++i) {
    out[i] = m[3 * i] * v[0] + m[3 * i + 1] * v[1] + m[3 * i + 2] * v[2];
  }
}

template <typename T>
void MatMul(const T* a, const T* b, T* out) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      out[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
}

// One leg at one pose: |B_i - A_i| - (gain L + l), with the platform pose
// from the device reading (R0, T0) of target b0 in target a0.
struct LegResidual {
  LegResidual(const double* r0, const double* t0, double reading, double gain)
      : reading_(reading), gain_(gain) {
    for (int k = 0; k < 9; ++k) r0_[k] = r0[k];
    for (int k = 0; k < 3; ++k) t0_[k] = t0[k];
  }

  template <typename T>
  bool operator()(const T* a, const T* b, const T* l, const T* a0, const T* ra0,
                  const T* b0, const T* rb0, T* residual) const {
    T Ra0[9], Rb0[9], R0[9], RaR0[9], R[9];
    Euler(ra0, Ra0);
    Euler(rb0, Rb0);
    for (int k = 0; k < 9; ++k) R0[k] = T(r0_[k]);
    MatMul(Ra0, R0, RaR0);
    // R = Ra0 R0 Rb0^T.
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        R[3 * i + j] = RaR0[3 * i] * Rb0[3 * j] + RaR0[3 * i + 1] * Rb0[3 * j + 1] +
                       RaR0[3 * i + 2] * Rb0[3 * j + 2];
    T at0[3], rb[3], rbi[3];
    MatVec(Ra0, t0_, at0);
    MatVec(R, b0, rb);
    MatVec(R, b, rbi);
    T d[3];
    for (int k = 0; k < 3; ++k) d[k] = a0[k] + at0[k] - rb[k] + rbi[k] - a[k];
    using std::sqrt;
    residual[0] = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) - (T(gain_ * reading_) + l[0]);
    return true;
  }

  double r0_[9], t0_[3], reading_, gain_;
};

// x = x0 + B delta for an orthonormal basis B (3 x k): a point kept on a
// line or a plane through its start.
class AffineManifold : public ceres::Manifold {
 public:
  explicit AffineManifold(std::vector<std::array<double, 3>> basis) : basis_(std::move(basis)) {}
  int AmbientSize() const override { return 3; }
  int TangentSize() const override { return static_cast<int>(basis_.size()); }
  bool Plus(const double* x, const double* delta, double* out) const override {
    for (int i = 0; i < 3; ++i) {
      out[i] = x[i];
      for (size_t k = 0; k < basis_.size(); ++k) out[i] += basis_[k][i] * delta[k];
    }
    return true;
  }
  bool PlusJacobian(const double*, double* j) const override {
    const int n = TangentSize();
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < n; ++k) j[i * n + k] = basis_[k][i];
    return true;
  }
  bool Minus(const double* y, const double* x, double* out) const override {
    for (size_t k = 0; k < basis_.size(); ++k) {
      out[k] = 0;
      for (int i = 0; i < 3; ++i) out[k] += basis_[k][i] * (y[i] - x[i]);
    }
    return true;
  }
  bool MinusJacobian(const double*, double* j) const override {
    for (size_t k = 0; k < basis_.size(); ++k)
      for (int i = 0; i < 3; ++i) j[k * 3 + i] = basis_[k][i];
    return true;
  }

 private:
  std::vector<std::array<double, 3>> basis_;
};

using Vec3 = std::array<double, 3>;

Vec3 Read3(toml::node_view<const toml::node> v, double scale = 1.0) {
  const auto* a = v.as_array();
  if (a == nullptr || a->size() != 3) throw std::runtime_error("expected a 3-array");
  Vec3 out;
  for (int k = 0; k < 3; ++k) out[k] = a->get(k)->value<double>().value() * scale;
  return out;
}

Vec3 Normalized(Vec3 v) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return {v[0] / n, v[1] / n, v[2] / n};
}

Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

Vec3 Sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

struct Robot {
  std::array<Vec3, 6> a, b;
  std::array<double, 6> l, gain;
  Vec3 a0, ra0, b0, rb0;  // angles in radians
};

Robot ReadRobot(const std::string& path) {
  const toml::table t = toml::parse_file(path);
  Robot r;
  const auto* legs = t["leg"].as_array();
  if (legs == nullptr || legs->size() != 6) throw std::runtime_error("expected six [[leg]]");
  for (int i = 0; i < 6; ++i) {
    const toml::node_view<const toml::node> leg{legs->get(i)};
    r.a[i] = Read3(leg["a"]);
    r.b[i] = Read3(leg["b"]);
    r.l[i] = leg["l"].value<double>().value();
    r.gain[i] = leg["gain"].value_or(1.0);
  }
  const auto target = t["target"];
  r.a0 = Read3(target["a0"]);
  r.ra0 = Read3(target["ra0"], kDeg);
  r.b0 = Read3(target["b0"]);
  r.rb0 = Read3(target["rb0"], kDeg);
  return r;
}

struct Row {
  double legs[6], r0[9], t0[3];
};

std::vector<Row> ReadData(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<std::string> header;
  std::vector<Row> rows;
  std::vector<int> col(12, -1);
  const char* names[12] = {"L1", "L2", "L3", "L4", "L5", "L6", "x", "y", "z", "rz", "ry", "rx"};
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<double> cells;
    std::stringstream ss(line);
    std::string cell;
    if (header.empty()) {
      while (std::getline(ss, cell, ',')) header.push_back(cell);
      for (int k = 0; k < 12; ++k)
        for (size_t j = 0; j < header.size(); ++j)
          if (header[j] == names[k]) col[k] = static_cast<int>(j);
      for (int k = 0; k < 12; ++k)
        if (col[k] < 0) throw std::runtime_error(std::string("missing column ") + names[k]);
      continue;
    }
    while (std::getline(ss, cell, ',')) cells.push_back(std::strtod(cell.c_str(), nullptr));
    Row r;
    for (int k = 0; k < 6; ++k) r.legs[k] = cells[col[k]];
    for (int k = 0; k < 3; ++k) r.t0[k] = cells[col[6 + k]];
    const double ang[3] = {cells[col[9]] * kDeg, cells[col[10]] * kDeg, cells[col[11]] * kDeg};
    Euler(ang, r.r0);
    rows.push_back(r);
  }
  return rows;
}

// Line and plane bases of the frame convention for points p1, p2, p3.
void Gauge(ceres::Problem& problem, std::array<Vec3, 6>& p) {
  const Vec3 u = Normalized(Sub(p[1], p[0]));
  const Vec3 n = Normalized(Cross(u, Sub(p[2], p[0])));
  const Vec3 e = Cross(n, u);
  problem.SetParameterBlockConstant(p[0].data());
  problem.SetManifold(p[1].data(), new AffineManifold({u}));
  problem.SetManifold(p[2].data(), new AffineManifold({u, e}));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: m1 ROBOT.toml DATA.csv [THREADS]\n";
    return 2;
  }
  Robot r = ReadRobot(argv[1]);
  const std::vector<Row> rows = ReadData(argv[2]);
  const auto t0 = std::chrono::steady_clock::now();
  ceres::Problem problem;
  for (const Row& row : rows) {
    for (int i = 0; i < 6; ++i) {
      auto* cost = new ceres::AutoDiffCostFunction<LegResidual, 1, 3, 3, 1, 3, 3, 3, 3>(
          new LegResidual(row.r0, row.t0, row.legs[i], r.gain[i]));
      problem.AddResidualBlock(cost, nullptr, r.a[i].data(), r.b[i].data(), &r.l[i],
                               r.a0.data(), r.ra0.data(), r.b0.data(), r.rb0.data());
    }
  }
  Gauge(problem, r.a);
  Gauge(problem, r.b);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  options.num_threads = argc > 3 ? std::atoi(argv[3]) : 2;
  options.max_num_iterations = 100;
  // Tight enough that the parameters agree with hexcal's within 1e-6 mm on
  // noise-free data; tighter only adds iterations at the rounding floor.
  options.function_tolerance = 1e-12;
  options.gradient_tolerance = 1e-12;
  options.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cerr << "ceres: " << rows.size() << " poses, " << summary.iterations.size() - 1
            << " iterations, final cost " << summary.final_cost << ", solve " << secs << " s, "
            << summary.message << "\n";
  std::cout.precision(17);
  const char* xyz = "xyz";
  for (int i = 0; i < 6; ++i) {
    for (int k = 0; k < 3; ++k) std::cout << "a" << i + 1 << "." << xyz[k] << "," << r.a[i][k] << "\n";
    for (int k = 0; k < 3; ++k) std::cout << "b" << i + 1 << "." << xyz[k] << "," << r.b[i][k] << "\n";
    std::cout << "l" << i + 1 << "," << r.l[i] << "\n";
  }
  const char* ang[3] = {"az", "ay", "ax"};
  for (int k = 0; k < 3; ++k) std::cout << "a0." << xyz[k] << "," << r.a0[k] << "\n";
  for (int k = 0; k < 3; ++k) std::cout << "ra0." << ang[k] << "," << r.ra0[k] / kDeg << "\n";
  for (int k = 0; k < 3; ++k) std::cout << "b0." << xyz[k] << "," << r.b0[k] << "\n";
  for (int k = 0; k < 3; ++k) std::cout << "rb0." << ang[k] << "," << r.rb0[k] / kDeg << "\n";
  return summary.IsSolutionUsable() ? 0 : 1;
}
