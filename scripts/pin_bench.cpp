// Pinocchio's C++ on the same model and states as `cargo bench -p plant --bench dynamics`,
// timed the same way (warm-up, then `batches` batches of `reps` passes over all states; each
// batch gives one per-call time). Built and run by plant/benches/dynamics.rs against the
// headers and libraries the PyPI `pin` wheel ships (cmeel.prefix/, plus the header-only
// cmeel-eigen and cmeel-urdfdom-headers), compiled with g++ -O3 -march=x86-64 -DNDEBUG: the
// baseline x86-64 our Rust build targets, so both sides get the same instruction set. The
// algorithms are instantiated here from the headers (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION is
// not defined), so they get those flags; only the URDF parser runs from the wheel's library,
// which is why Eigen's alignment is held at the wheel's 16 bytes (see dynamics.rs).
//
// Usage: pin_bench MODEL.urdf STATES.txt BATCHES REPS WARMUP_PASSES
// STATES.txt: "n_states n_joints", then per state q, qd, qdd, tau (n_joints each), joints in
// the order joint1..jointN, mapped to Pinocchio's indices by name.
// Prints JSON on stdout: per-call nanoseconds per batch for each algorithm, and the aba
// accelerations of every state (so the caller can check it timed the same dynamics).

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace {

// Google Benchmark's DoNotOptimize/ClobberMemory: the optimiser must assume `p` is read.
template <class T>
inline void escape(T const& p) {
  asm volatile("" : : "g"(&p) : "memory");
}

struct State {
  Eigen::VectorXd q, qd, qdd, tau;
};

[[noreturn]] void fail(const std::string& msg) {
  std::cerr << "pin_bench: " << msg << std::endl;
  std::exit(2);
}

// Per-call nanoseconds for each of `batches` batches of `reps` passes over all states.
template <class F>
std::vector<double> time_batches(const std::vector<State>& states, int batches, int reps,
                                 int warmup, F&& f) {
  for (int w = 0; w < warmup; ++w)
    for (const State& s : states) f(s);
  std::vector<double> out;
  out.reserve(batches);
  for (int b = 0; b < batches; ++b) {
    auto t0 = std::chrono::steady_clock::now();
    for (int r = 0; r < reps; ++r)
      for (const State& s : states) f(s);
    auto t1 = std::chrono::steady_clock::now();
    double ns = std::chrono::duration<double, std::nano>(t1 - t0).count();
    out.push_back(ns / (double(reps) * double(states.size())));
  }
  return out;
}

void print_array(const char* key, const std::vector<double>& v, bool last = false) {
  std::printf("\"%s\":[", key);
  for (size_t i = 0; i < v.size(); ++i) std::printf(i ? ",%.17g" : "%.17g", v[i]);
  std::printf("]%s", last ? "" : ",");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 6) fail("usage: pin_bench MODEL.urdf STATES.txt BATCHES REPS WARMUP_PASSES");
  const int batches = std::atoi(argv[3]), reps = std::atoi(argv[4]), warmup = std::atoi(argv[5]);
  if (batches < 1 || reps < 1 || warmup < 0) fail("BATCHES and REPS must be >= 1, WARMUP >= 0");

  pinocchio::Model model;
  try {
    pinocchio::urdf::buildModel(argv[1], model);
  } catch (const std::exception& e) {
    fail(std::string("cannot load ") + argv[1] + ": " + e.what());
  }
  pinocchio::Data data(model);

  std::ifstream in(argv[2]);
  size_t n_states = 0, n = 0;
  if (!(in >> n_states >> n)) fail(std::string("cannot read the header of ") + argv[2]);
  if (n != size_t(model.nv) || model.nq != model.nv)
    fail("the states have " + std::to_string(n) + " joints, the model nq=" +
         std::to_string(model.nq) + " nv=" + std::to_string(model.nv));

  // Our joint k is `joint{k+1}`; find where Pinocchio keeps it.
  std::vector<int> idx(n);
  for (size_t k = 0; k < n; ++k) {
    const std::string name = "joint" + std::to_string(k + 1);
    if (!model.existJointName(name)) fail("no joint " + name + " in " + argv[1]);
    const auto& j = model.joints[model.getJointId(name)];
    if (j.nq() != 1 || j.nv() != 1) fail(name + " is not a 1-dof joint");
    idx[k] = j.idx_v();
  }

  std::vector<State> states(n_states);
  for (size_t s = 0; s < n_states; ++s) {
    State& st = states[s];
    for (Eigen::VectorXd* v : {&st.q, &st.qd, &st.qdd, &st.tau}) {
      v->setZero(model.nv);
      for (size_t k = 0; k < n; ++k)
        if (!(in >> (*v)[idx[k]])) fail("state " + std::to_string(s) + " is short");
    }
  }
  const Eigen::VectorXd damping = model.damping;
  Eigen::VectorXd tau_eff(model.nv), rhs(model.nv);

  // Inverse dynamics without friction, as plant::rnea.
  auto rnea = [&](const State& s) {
    pinocchio::rnea(model, data, s.q, s.qd, s.qdd);
    escape(data.tau);
  };
  // M(q), upper triangle (Pinocchio's output; plant::crba fills both).
  auto crba = [&](const State& s) {
    pinocchio::crba(model, data, s.q);
    escape(data.M);
  };
  // Forward dynamics with the viscous friction of Eq. (5), as plant::forward_dynamics.
  auto aba = [&](const State& s) {
    tau_eff.noalias() = s.tau - damping.cwiseProduct(s.qd);
    pinocchio::aba(model, data, s.q, s.qd, tau_eff);
    escape(data.ddq);
  };
  // The same through the mass matrix, as plant::forward_dynamics does it: M, h + g, then a
  // sparse Cholesky (Pinocchio's L D L^T over the tree).
  auto chol = [&](const State& s) {
    pinocchio::crba(model, data, s.q);
    pinocchio::nonLinearEffects(model, data, s.q, s.qd);
    rhs.noalias() = s.tau - data.nle - damping.cwiseProduct(s.qd);
    pinocchio::cholesky::decompose(model, data);
    pinocchio::cholesky::solve(model, data, rhs);
    escape(rhs);
  };

  // The accelerations, in our joint order, before timing (also a check that both FD agree).
  std::vector<double> qdd_aba, qdd_chol;
  for (const State& s : states) {
    aba(s);
    Eigen::VectorXd a = data.ddq;
    chol(s);
    for (size_t k = 0; k < n; ++k) {
      qdd_aba.push_back(a[idx[k]]);
      qdd_chol.push_back(rhs[idx[k]]);
    }
  }

  const std::vector<double> t_rnea = time_batches(states, batches, reps, warmup, rnea);
  const std::vector<double> t_crba = time_batches(states, batches, reps, warmup, crba);
  const std::vector<double> t_aba = time_batches(states, batches, reps, warmup, aba);
  const std::vector<double> t_chol = time_batches(states, batches, reps, warmup, chol);

  std::printf("{\"pinocchio\":\"%s\",\"eigen\":\"%d.%d.%d\",", PINOCCHIO_VERSION,
              EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION);
  print_array("rnea_ns", t_rnea);
  print_array("crba_ns", t_crba);
  print_array("aba_ns", t_aba);
  print_array("crba_nle_cholesky_ns", t_chol);
  print_array("qdd_aba", qdd_aba);
  print_array("qdd_cholesky", qdd_chol, true);
  std::printf("}\n");
  return 0;
}
