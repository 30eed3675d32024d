// The regressor calls of a batch in one call: Pinocchio's own
// computeJointTorqueRegressor (header-only here), looped over the runs in C++.
//
// A Python-level call costs about 1 µs on a 2-joint arm, of which the algorithm is
// about 0.3 µs; this loop removes the rest. The model is rebuilt here from the
// Python model's joint types, axes, placements and parents (arsmc/native.py checks
// it against the Python model before using it): nothing crosses a library boundary,
// and nothing links against libpinocchio.
//
// C interface (loaded with ctypes), row-major arrays of doubles.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <string>

namespace pin = pinocchio;

namespace {

struct Arm {
  pin::Model model;
  pin::Data data;
};

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

}  // namespace

extern "C" {

// The interface's version: arsmc/native.py loads a library only if it matches (a stale
// build from another version of this file is ignored, not called).
int arsmc_abi_version() { return 3; }

// Joint types: 0-2 revolute about x, y, z; 3 revolute about ``axis``; 4-6 prismatic
// along x, y, z; 7 prismatic along ``axis``; 8-10 continuous about x, y, z;
// 11 continuous about ``axis``. ``placements``: per joint a row-major rotation (9)
// then a translation (3). Returns NULL for an unknown type.
void* arsmc_arm_create(int joints, const int* types, const double* axes,
                       const double* placements, const int* parents, const double* gravity) {
  auto* arm = new Arm();
  for (int i = 0; i < joints; ++i) {
    Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> rotation(placements + 12 * i);
    Eigen::Map<const Eigen::Vector3d> translation(placements + 12 * i + 9);
    Eigen::Map<const Eigen::Vector3d> axis(axes + 3 * i);
    const pin::SE3 placement{Eigen::Matrix3d(rotation), Eigen::Vector3d(translation)};
    const pin::JointIndex parent = static_cast<pin::JointIndex>(parents[i]);
    const std::string name = "joint" + std::to_string(i + 1);
    pin::JointIndex id;
    switch (types[i]) {
      case 0: id = arm->model.addJoint(parent, pin::JointModelRX(), placement, name); break;
      case 1: id = arm->model.addJoint(parent, pin::JointModelRY(), placement, name); break;
      case 2: id = arm->model.addJoint(parent, pin::JointModelRZ(), placement, name); break;
      case 3:
        id = arm->model.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), placement, name);
        break;
      case 4: id = arm->model.addJoint(parent, pin::JointModelPX(), placement, name); break;
      case 5: id = arm->model.addJoint(parent, pin::JointModelPY(), placement, name); break;
      case 6: id = arm->model.addJoint(parent, pin::JointModelPZ(), placement, name); break;
      case 7:
        id = arm->model.addJoint(parent, pin::JointModelPrismaticUnaligned(axis), placement, name);
        break;
      case 8: id = arm->model.addJoint(parent, pin::JointModelRUBX(), placement, name); break;
      case 9: id = arm->model.addJoint(parent, pin::JointModelRUBY(), placement, name); break;
      case 10: id = arm->model.addJoint(parent, pin::JointModelRUBZ(), placement, name); break;
      case 11:
        id = arm->model.addJoint(parent, pin::JointModelRevoluteUnboundedUnaligned(axis),
                                 placement, name);
        break;
      default:
        delete arm;
        return nullptr;
    }
    arm->model.appendBodyToJoint(id, pin::Inertia::Zero(), pin::SE3::Identity());
  }
  arm->model.gravity.linear(Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(gravity)));
  arm->data = pin::Data(arm->model);
  return arm;
}

void arsmc_arm_destroy(void* arm) { delete static_cast<Arm*>(arm); }

// Sizes of an arm: nq, nv, regressor columns.
void arsmc_arm_sizes(void* handle, int* sizes) {
  const auto* arm = static_cast<Arm*>(handle);
  sizes[0] = arm->model.nq;
  sizes[1] = arm->model.nv;
  sizes[2] = 10 * (arm->model.njoints - 1);
}

// For every run b of ``batch``: raw[b, 0] = R_plus(q, v_plus, a), raw[b, 1] =
// R_free(q, v_minus, 0) and, if ``gravity`` is not NULL, raw[b, 2] = R_gravity(q, 0, 0).
// q: (batch, nq); v_plus, v_minus, a: (batch, nv); raw: (batch, 3, nv, columns).
void arsmc_regressor_triples(void* plus, void* free, void* gravity, int batch, const double* q,
                             const double* v_plus, const double* v_minus, const double* a,
                             double* raw) {
  auto* P = static_cast<Arm*>(plus);
  auto* F = static_cast<Arm*>(free);
  auto* G = static_cast<Arm*>(gravity);
  const Eigen::Index nq = P->model.nq, nv = P->model.nv;
  const Eigen::Index columns = 10 * (P->model.njoints - 1);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(nv);
  for (int b = 0; b < batch; ++b) {
    Eigen::Map<const Eigen::VectorXd> q_b(q + b * nq, nq);
    Eigen::Map<const Eigen::VectorXd> plus_b(v_plus + b * nv, nv);
    Eigen::Map<const Eigen::VectorXd> minus_b(v_minus + b * nv, nv);
    Eigen::Map<const Eigen::VectorXd> a_b(a + b * nv, nv);
    double* out = raw + static_cast<Eigen::Index>(b) * 3 * nv * columns;
    Eigen::Map<RowMajor>(out, nv, columns) =
        pin::computeJointTorqueRegressor(P->model, P->data, q_b, plus_b, a_b);
    Eigen::Map<RowMajor>(out + nv * columns, nv, columns) =
        pin::computeJointTorqueRegressor(F->model, F->data, q_b, minus_b, zero);
    if (G != nullptr) {
      Eigen::Map<RowMajor>(out + 2 * nv * columns, nv, columns) =
          pin::computeJointTorqueRegressor(G->model, G->data, q_b, zero, zero);
    }
  }
}

// The dynamics of an arm for the compiled run loop (arsmc/compiled.py): its inertias
// (10 standard parameters per body, Pinocchio's toDynamicParameters order) and
// armature. arsmc/native.py checks the rebuilt dynamics against Pinocchio's in Python.
void arsmc_arm_set_dynamics(void* handle, const double* parameters, const double* armature) {
  auto* arm = static_cast<Arm*>(handle);
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(arm->model.njoints); ++i) {
    Eigen::Map<const Eigen::Matrix<double, 10, 1>> pi(parameters + 10 * (i - 1));
    arm->model.inertias[i] = pin::Inertia::FromDynamicParameters(pi);
  }
  arm->model.armature = Eigen::Map<const Eigen::VectorXd>(armature, arm->model.nv);
  arm->data = pin::Data(arm->model);
}

// One run, every argument a pointer (the compiled loop calls these by address):
// ddq = ABA(q, v, tau); tau = RNEA(q, v, a); raw = the triple of
// arsmc_regressor_triples for one run.
void arsmc_aba(void* handle, const double* q, const double* v, const double* tau, double* ddq) {
  auto* arm = static_cast<Arm*>(handle);
  const Eigen::Index nq = arm->model.nq, nv = arm->model.nv;
  Eigen::Map<Eigen::VectorXd>(ddq, nv) = pin::aba(
      arm->model, arm->data, Eigen::Map<const Eigen::VectorXd>(q, nq),
      Eigen::Map<const Eigen::VectorXd>(v, nv), Eigen::Map<const Eigen::VectorXd>(tau, nv));
}

void arsmc_rnea(void* handle, const double* q, const double* v, const double* a, double* tau) {
  auto* arm = static_cast<Arm*>(handle);
  const Eigen::Index nq = arm->model.nq, nv = arm->model.nv;
  Eigen::Map<Eigen::VectorXd>(tau, nv) = pin::rnea(
      arm->model, arm->data, Eigen::Map<const Eigen::VectorXd>(q, nq),
      Eigen::Map<const Eigen::VectorXd>(v, nv), Eigen::Map<const Eigen::VectorXd>(a, nv));
}

void arsmc_triple(void* plus, void* free, void* gravity, const double* q, const double* v_plus,
                  const double* v_minus, const double* a, double* raw) {
  arsmc_regressor_triples(plus, free, gravity, 1, q, v_plus, v_minus, a, raw);
}

// One regressor call (interface 3): out (nv x columns, row-major) = R(q, v, a) on the
// arm of ``handle``. The sampled loop's observer needs R_F(q ± h dq, 0, dq) alone.
void arsmc_regressor(void* handle, const double* q, const double* v, const double* a,
                     double* out) {
  auto* arm = static_cast<Arm*>(handle);
  const Eigen::Index nq = arm->model.nq, nv = arm->model.nv;
  const Eigen::Index columns = 10 * (arm->model.njoints - 1);
  Eigen::Map<RowMajor>(out, nv, columns) = pin::computeJointTorqueRegressor(
      arm->model, arm->data, Eigen::Map<const Eigen::VectorXd>(q, nq),
      Eigen::Map<const Eigen::VectorXd>(v, nv), Eigen::Map<const Eigen::VectorXd>(a, nv));
}

}  // extern "C"
