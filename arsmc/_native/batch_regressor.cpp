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
#include <vector>

namespace pin = pinocchio;

namespace {

template <typename T>
using Aligned = std::vector<T, Eigen::aligned_allocator<T>>;

// The buffers of the polarized pass (arsmc_polarized), per joint.
struct Work {
  Aligned<pin::SE3> liMi;
  Aligned<pin::Motion> v_plus, a_plus, v_minus, a_minus, a_gravity;
  Eigen::Matrix<double, 6, 10> Y;  // a body's (A - B) columns, moved up the tree
  Eigen::Matrix<double, 6, 4> Yg;  // its gravity columns (the other six are zero)
  double* difference = nullptr;    // (nv, columns), row-major
  double* gravity = nullptr;       // (nv, columns), row-major, or NULL
  Eigen::Index nv = 0, columns = 0;
};

struct Arm {
  pin::Model model;
  pin::Data data;
  Work work;
};

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstVector = Eigen::Map<const Eigen::VectorXd>;

// One forward step of the polarized pass for joint i: the placement, then the velocities
// and accelerations of the three regressor evaluations of the polarization identity,
// each as computeJointTorqueRegressor's forward step makes them:
// (v+, a+) of R_P(q, v+, a), (v-, a-) of R_F(q, v-, 0), and gravity's of R_G(q, 0, 0).
struct PolarizedForward : pin::fusion::JointUnaryVisitorBase<PolarizedForward> {
  typedef boost::fusion::vector<const pin::Model&, Work&, const ConstVector&, const ConstVector&,
                                const ConstVector&, const ConstVector&>
      ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel>& jmodel,
                   pin::JointDataBase<typename JointModel::JointDataDerived>& jdata,
                   const pin::Model& model, Work& w, const ConstVector& q,
                   const ConstVector& v_plus, const ConstVector& v_minus, const ConstVector& a) {
    const pin::JointIndex i = jmodel.id();
    const pin::JointIndex parent = model.parents[i];
    jmodel.calc(jdata.derived(), q, v_plus);
    w.liMi[i] = model.jointPlacements[i] * jdata.M();
    const pin::SE3& M = w.liMi[i];

    w.v_plus[i] = jdata.v();
    if (parent > 0) w.v_plus[i] += M.actInv(w.v_plus[parent]);
    w.a_plus[i] = jdata.c() + (w.v_plus[i] ^ jdata.v());
    w.a_plus[i] += jdata.S() * jmodel.jointVelocitySelector(a);
    w.a_plus[i] += M.actInv(w.a_plus[parent]);

    // The joint types rebuilt here have no velocity bias (c = 0) at any velocity.
    const pin::Motion joint_minus(jdata.S() * jmodel.jointVelocitySelector(v_minus));
    w.v_minus[i] = joint_minus;
    if (parent > 0) w.v_minus[i] += M.actInv(w.v_minus[parent]);
    w.a_minus[i] = w.v_minus[i] ^ joint_minus;
    w.a_minus[i] += M.actInv(w.a_minus[parent]);

    w.a_gravity[i] = M.actInv(w.a_gravity[parent]);
  }
};

// One backward step: joint j's rows of body i's columns, then the body's columns moved
// into the parent's frame.
struct PolarizedBackward : pin::fusion::JointUnaryVisitorBase<PolarizedBackward> {
  typedef boost::fusion::vector<const pin::Model&, Work&, const Eigen::Index&> ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel>& jmodel,
                   pin::JointDataBase<typename JointModel::JointDataDerived>& jdata,
                   const pin::Model& model, Work& w, const Eigen::Index& column) {
    const pin::JointIndex j = jmodel.id();
    if constexpr (JointModel::NV == 1) {  // every joint type arsmc_arm_create makes
      const Eigen::Index at = jmodel.idx_v() * w.columns + column;
      Eigen::Map<Eigen::Matrix<double, 1, 10>>(w.difference + at) = jdata.S().transpose() * w.Y;
      if (w.gravity != nullptr) {
        Eigen::Map<Eigen::Matrix<double, 1, 4>>(w.gravity + at) = jdata.S().transpose() * w.Yg;
      }
    } else {
      Eigen::Map<RowMajor> difference(w.difference, w.nv, w.columns);
      difference.block(jmodel.idx_v(), column, jmodel.nv(), 10) = jdata.S().transpose() * w.Y;
      if (w.gravity != nullptr) {
        Eigen::Map<RowMajor> gravity(w.gravity, w.nv, w.columns);
        gravity.block(jmodel.idx_v(), column, jmodel.nv(), 4) = jdata.S().transpose() * w.Yg;
      }
    }
    if (model.parents[j] > 0) {
      pin::forceSet::se3Action(w.liMi[j], w.Y, w.Y);
      if (w.gravity != nullptr) pin::forceSet::se3Action(w.liMi[j], w.Yg, w.Yg);
    }
  }
};

}  // namespace

extern "C" {

// The interface's version: arsmc/native.py loads a library only if it matches (a stale
// build from another version of this file is ignored, not called).
int arsmc_abi_version() { return 4; }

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
  Work& w = arm->work;
  const auto n = static_cast<std::size_t>(arm->model.njoints);
  w.liMi.assign(n, pin::SE3::Identity());
  for (auto* motions : {&w.v_plus, &w.a_plus, &w.v_minus, &w.a_minus, &w.a_gravity}) {
    motions->assign(n, pin::Motion::Zero());
  }
  w.nv = arm->model.nv;
  w.columns = 10 * (arm->model.njoints - 1);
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

// The dynamics of an arm for the compiled run loop (arsmc/compiled.py): its inertias,
// per body 13 numbers as Pinocchio stores them (mass, centre of mass (3), rotational
// inertia about it (3 x 3, row-major): no conversion, so the same bits), and armature.
// arsmc/native.py checks the rebuilt dynamics against Pinocchio's in Python.
void arsmc_arm_set_dynamics(void* handle, const double* inertias, const double* armature) {
  auto* arm = static_cast<Arm*>(handle);
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(arm->model.njoints); ++i) {
    const double* body = inertias + 13 * (i - 1);
    const Eigen::Matrix3d rotational =
        Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(body + 4);
    arm->model.inertias[i] = pin::Inertia(body[0], Eigen::Map<const Eigen::Vector3d>(body + 1),
                                          pin::Symmetric3(rotational));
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
  Eigen::Map<Eigen::VectorXd>(ddq, nv) =
      pin::aba(arm->model, arm->data, Eigen::Map<const Eigen::VectorXd>(q, nq),
               Eigen::Map<const Eigen::VectorXd>(v, nv), Eigen::Map<const Eigen::VectorXd>(tau, nv),
               pin::Convention::WORLD);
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

// The polarization identity's regressor for one run in one pass (arsmc/polarization.py):
// raw[0] = R_P(q, v+, a) - R_F(q, v-, 0), raw[1] = 0 and, if ``gravity`` is not NULL,
// raw[2] = R_G(q, 0, 0); the same numbers as the difference of
// arsmc_regressor_triples' first two slots, to round-off. The three evaluations share
// the joint placements, and the body regressors of the first two are subtracted before
// they are carried up the tree: one backward sweep for both (and one for gravity, on its
// four nonzero columns per body) instead of three of ten.
void arsmc_polarized(void* plus, void* free, void* gravity, const double* q,
                     const double* v_plus, const double* v_minus, const double* a, double* raw) {
  auto* P = static_cast<Arm*>(plus);
  auto* F = static_cast<Arm*>(free);
  auto* G = static_cast<Arm*>(gravity);
  const pin::Model& model = P->model;
  Work& w = P->work;
  const Eigen::Index nq = model.nq, nv = model.nv, columns = w.columns;
  const ConstVector q_(q, nq), plus_(v_plus, nv), minus_(v_minus, nv), a_(a, nv);
  w.a_plus[0] = -model.gravity;
  w.a_minus[0] = -F->model.gravity;
  if (G != nullptr) {
    w.a_gravity[0] = -G->model.gravity;
  } else {
    w.a_gravity[0].setZero();
  }
  PolarizedForward::ArgsType forward(model, w, q_, plus_, minus_, a_);
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(model.njoints); ++i) {
    PolarizedForward::run(model.joints[i], P->data.joints[i], forward);
  }
  w.difference = raw;
  w.gravity = G != nullptr ? raw + 2 * nv * columns : nullptr;
  Eigen::Map<RowMajor>(raw, 2 * nv, columns).setZero();
  if (w.gravity != nullptr) Eigen::Map<RowMajor>(w.gravity, nv, columns).setZero();
  const pin::Motion rest = pin::Motion::Zero();
  for (pin::JointIndex i = static_cast<pin::JointIndex>(model.njoints) - 1; i > 0; --i) {
    w.Y = pin::bodyRegressor(w.v_plus[i], w.a_plus[i]);
    w.Y -= pin::bodyRegressor(w.v_minus[i], w.a_minus[i]);
    if (w.gravity != nullptr) w.Yg = pin::bodyRegressor(rest, w.a_gravity[i]).leftCols<4>();
    const Eigen::Index column = 10 * (static_cast<Eigen::Index>(i) - 1);
    PolarizedBackward::ArgsType backward(model, w, column);
    for (pin::JointIndex j = i; j > 0; j = model.parents[j]) {
      PolarizedBackward::run(model.joints[j], P->data.joints[j], backward);
    }
  }
}

// arsmc_polarized for every run b of ``batch`` (arrays as arsmc_regressor_triples').
void arsmc_polarized_batch(void* plus, void* free, void* gravity, int batch, const double* q,
                           const double* v_plus, const double* v_minus, const double* a,
                           double* raw) {
  const auto* P = static_cast<Arm*>(plus);
  const Eigen::Index nq = P->model.nq, nv = P->model.nv, size = 3 * nv * P->work.columns;
  for (int b = 0; b < batch; ++b) {
    arsmc_polarized(plus, free, gravity, q + b * nq, v_plus + b * nv, v_minus + b * nv, a + b * nv,
                    raw + b * size);
  }
}

}  // extern "C"
