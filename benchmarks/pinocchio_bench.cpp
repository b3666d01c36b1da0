// Pinocchio's C++ algorithms on a URDF, timed in a loop without any binding: the baseline of
// benchmarks/pinocchio_cpp.py (which compiles this file once and runs it for every robot).
//
//   pinocchio_bench ROBOT.urdf names
//   pinocchio_bench ROBOT.urdf check STATES
//   pinocchio_bench ROBOT.urdf time STATES CALLS_ABA CALLS_CRBA CALLS_RNEA CALLS_ABA_DERIVATIVES
//
// "names" prints the number of joints and their names, one a line (Pinocchio's order of the
// coordinates).
// STATES is a text file: the gravity (3 numbers), the number of states k and of velocities n, then
// k rows of q (n), v (n), tau (n) and a (n), in Pinocchio's order.
// "check" prints, at every state, aba(q, v, tau), crba(q) (the full symmetric matrix, row by row),
// rnea(q, v, a) and computeABADerivatives(q, v, tau) (ddq_dq, ddq_dv, Minv), each on a line of its
// own with 17 significant digits.
// "time" prints, for each algorithm, "name seconds": the median over REPEATS blocks of CALLS calls
// at the first state, the first entry of q moved by 1e-12 at every call (as benchmarks/c_loop.py
// does for the generated C) so that nothing is hoisted out of the loop.

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include "pinocchio/algorithm/aba-derivatives.hpp"
#include "pinocchio/algorithm/aba.hpp"
#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/multibody.hpp"
#include "pinocchio/parsers/urdf.hpp"

namespace {

constexpr int REPEATS = 15;
double sink = 0.0;

double now() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

void print_row(const char* label, const Eigen::MatrixXd& m) {
  std::printf("%s", label);
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) std::printf(" %.17g", m(i, j));
  std::printf("\n");
}

Eigen::MatrixXd symmetric(const Eigen::MatrixXd& upper) {
  Eigen::MatrixXd m = upper;
  m.triangularView<Eigen::StrictlyLower>() = m.transpose();
  return m;
}

template <typename Call>
void time_algorithm(const char* name, long calls, Eigen::VectorXd& q, Call call) {
  const double base = q[0];
  double samples[REPEATS];
  for (int r = 0; r < REPEATS; ++r) {
    const double t0 = now();
    for (long k = 0; k < calls; ++k) {
      q[0] = base + 1e-12 * k;
      sink += call();
    }
    samples[r] = (now() - t0) / calls;
  }
  q[0] = base;
  std::sort(samples, samples + REPEATS);
  std::printf("%s %.6e\n", name, samples[REPEATS / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 2 ? argv[2] : "";
  if (!(mode == "names" && argc == 3) && !(mode == "check" && argc == 4) && !(mode == "time" && argc == 8)) {
    std::fprintf(stderr, "usage: %s ROBOT.urdf names | check STATES | time STATES CALLS x 4\n", argv[0]);
    return 2;
  }
  pinocchio::Model model;
  pinocchio::urdf::buildModel(argv[1], model);
  if (mode == "names") {
    std::printf("%zu\n", model.names.size() - 1);
    for (std::size_t j = 1; j < model.names.size(); ++j) std::printf("%s\n", model.names[j].c_str());
    return 0;
  }
  std::ifstream in(argv[3]);
  Eigen::Vector3d g;
  long k = 0, n = 0;
  in >> g[0] >> g[1] >> g[2] >> k >> n;
  if (!in || k < 1 || n != model.nv || model.nq != model.nv) {
    std::fprintf(stderr, "%s: %s does not hold states of this model (nq %d, nv %d)\n", argv[0], argv[3],
                 model.nq, model.nv);
    return 2;
  }
  model.gravity.linear(g);
  std::vector<Eigen::VectorXd> q(k), v(k), tau(k), a(k);
  for (long s = 0; s < k; ++s) {
    for (auto* x : {&q[s], &v[s], &tau[s], &a[s]}) {
      x->resize(n);
      for (long i = 0; i < n; ++i) in >> (*x)[i];
    }
  }
  if (!in) {
    std::fprintf(stderr, "%s: %s is cut short\n", argv[0], argv[3]);
    return 2;
  }
  pinocchio::Data data(model);

  if (mode == "check") {
    for (long s = 0; s < k; ++s) {
      print_row("aba", pinocchio::aba(model, data, q[s], v[s], tau[s]).transpose());
      print_row("crba", symmetric(pinocchio::crba(model, data, q[s])));
      print_row("rnea", pinocchio::rnea(model, data, q[s], v[s], a[s]).transpose());
      pinocchio::computeABADerivatives(model, data, q[s], v[s], tau[s]);
      print_row("ddq_dq", data.ddq_dq);
      print_row("ddq_dv", data.ddq_dv);
      print_row("minv", symmetric(data.Minv));
    }
    return 0;
  }

  const long calls[4] = {std::atol(argv[4]), std::atol(argv[5]), std::atol(argv[6]), std::atol(argv[7])};
  Eigen::VectorXd& q0 = q[0];
  time_algorithm("aba", calls[0], q0, [&] { return pinocchio::aba(model, data, q0, v[0], tau[0])[0]; });
  time_algorithm("crba", calls[1], q0, [&] { return pinocchio::crba(model, data, q0)(0, n - 1); });
  time_algorithm("rnea", calls[2], q0, [&] { return pinocchio::rnea(model, data, q0, v[0], a[0])[0]; });
  time_algorithm("computeABADerivatives", calls[3], q0, [&] {
    pinocchio::computeABADerivatives(model, data, q0, v[0], tau[0]);
    return data.ddq_dq(n - 1, 0) + data.ddq_dv(0, n - 1) + data.Minv(0, n - 1);
  });
  std::fprintf(stderr, "%g\n", sink);
  return 0;
}
