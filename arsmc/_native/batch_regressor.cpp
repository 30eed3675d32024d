// The regressor calls of a batch in one call: Pinocchio's own
// computeJointTorqueRegressor (header-only here), looped over the runs in C++.
//
// A Python-level call costs about 1 µs on a 2-joint arm, of which the algorithm is
// about 0.3 µs; this loop removes the rest. The model is rebuilt here from the
// Python model's joint types, axes, placements and parents (arsmc/native.py checks
// it against the Python model before using it): nothing crosses a library boundary,
// and nothing links against libpinocchio.
//
// The continuous compiled loop (arsmc/compiled.py) takes ABA and the polarized pass of a
// whole batch in one call each, on lanes (lanes.hpp): Pinocchio's algorithms on a scalar
// type of kWidth doubles, so one call advances kWidth runs.
//
// C interface (loaded with ctypes), row-major arrays of doubles.
#include "lanes.hpp"

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <memory>
#include <string>
#include <type_traits>
#include <vector>

namespace pin = pinocchio;

namespace {

template <typename T>
using Aligned = std::vector<T, Eigen::aligned_allocator<T>>;

// The buffers of the polarized pass (arsmc_polarized), per joint, for a scalar type S.
template <typename S, typename Model>
struct WorkTpl {
  typedef pin::SE3Tpl<S> SE3;
  typedef pin::MotionTpl<S> Motion;
  Aligned<SE3> liMi;
  Aligned<Motion> v_plus, a_plus, v_minus, a_minus, a_gravity;
  Eigen::Matrix<S, 6, 10> Y;  // a body's (A - B) columns, moved up the tree
  Eigen::Matrix<S, 6, 4> Yg;  // its gravity columns (the other six are zero)
  Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> difference, gravity;
  Eigen::Index columns = 0;
  bool with_gravity = false;

  void resize(const Model& model) {
    const auto n = static_cast<std::size_t>(model.njoints);
    liMi.assign(n, SE3::Identity());
    for (auto* motions : {&v_plus, &a_plus, &v_minus, &a_minus, &a_gravity}) {
      motions->assign(n, Motion::Zero());
    }
    columns = 10 * (model.njoints - 1);
    difference.setZero(model.nv, columns);
    gravity.setZero(model.nv, columns);
  }
};

// The joint types of the lane arms (lanes.hpp): revolute and prismatic about an axis,
// and the mimic joint Pinocchio's data structures name (never built here).
template <typename _Scalar, int _Options>
struct ArmJoints {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pin::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
  typedef pin::JointModelPrismaticUnalignedTpl<Scalar, Options> JointModelPrismaticUnaligned;
  typedef pin::JointModelMimicTpl<Scalar, Options, ArmJoints> JointModelMimic;
  typedef boost::variant<JointModelRX, JointModelRY, JointModelRZ, JointModelRevoluteUnaligned,
                         JointModelPX, JointModelPY, JointModelPZ, JointModelPrismaticUnaligned,
                         boost::recursive_wrapper<JointModelMimic>>
      JointModelVariant;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pin::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
  typedef pin::JointDataPrismaticUnalignedTpl<Scalar, Options> JointDataPrismaticUnaligned;
  typedef pin::JointDataMimicTpl<Scalar, Options, ArmJoints> JointDataMimic;
  typedef boost::variant<JointDataRX, JointDataRY, JointDataRZ, JointDataRevoluteUnaligned,
                         JointDataPX, JointDataPY, JointDataPZ, JointDataPrismaticUnaligned,
                         boost::recursive_wrapper<JointDataMimic>>
      JointDataVariant;
};

using Work = WorkTpl<double, pin::Model>;

// An arm on scalar type S with the joint types of ArmJoints (lanes.hpp): Pinocchio's
// model and data, the polarized pass's buffers and the inputs of one call.
template <typename S>
struct LaneArm {
  typedef pin::ModelTpl<S, 0, ArmJoints> Model;
  typedef pin::DataTpl<S, 0, ArmJoints> Data;
  typedef Eigen::Matrix<S, Eigen::Dynamic, 1> Vector;
  Model model;
  Data data;
  WorkTpl<S, Model> work;
  Vector q, v, u, a;
};

// The lanes of a call of the batch entry points (interface 5). Four: on the paper's arm
// eight lanes cost more per run (ABA 0.51 against 0.44 us, the polarized pass 0.93
// against 0.79 us in a batch of 64), the registers no longer holding the lanes.
constexpr int kWidth = 4;
using Wide = arsmc::Lanes<kWidth>;

struct Arm {
  pin::Model model;
  pin::Data data;
  Work work;
  // The same arm on lanes (null where a joint type is not one of ArmJoints).
  std::unique_ptr<LaneArm<Wide>> wide;
  std::unique_ptr<LaneArm<arsmc::Lanes1>> one;
};

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstVector = Eigen::Map<const Eigen::VectorXd>;

// One forward step of the polarized pass for joint i: the placement, then the velocities
// and accelerations of the three regressor evaluations of the polarization identity,
// each as computeJointTorqueRegressor's forward step makes them:
// (v+, a+) of R_P(q, v+, a), (v-, a-) of R_F(q, v-, 0), and gravity's of R_G(q, 0, 0).
template <typename Model, typename W, typename Vector>
struct PolarizedForward
    : pin::fusion::JointUnaryVisitorBase<PolarizedForward<Model, W, Vector>> {
  typedef boost::fusion::vector<const Model&, W&, const Vector&, const Vector&, const Vector&,
                                const Vector&>
      ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel>& jmodel,
                   pin::JointDataBase<typename JointModel::JointDataDerived>& jdata,
                   const Model& model, W& w, const Vector& q, const Vector& v_plus,
                   const Vector& v_minus, const Vector& a) {
    typedef typename W::Motion Motion;
    const pin::JointIndex i = jmodel.id();
    const pin::JointIndex parent = model.parents[i];
    jmodel.calc(jdata.derived(), q, v_plus);
    w.liMi[i] = model.jointPlacements[i] * jdata.M();
    const auto& M = w.liMi[i];

    w.v_plus[i] = jdata.v();
    if (parent > 0) w.v_plus[i] += M.actInv(w.v_plus[parent]);
    w.a_plus[i] = jdata.c() + (w.v_plus[i] ^ jdata.v());
    w.a_plus[i] += jdata.S() * jmodel.jointVelocitySelector(a);
    w.a_plus[i] += M.actInv(w.a_plus[parent]);

    // The joint types rebuilt here have no velocity bias (c = 0) at any velocity.
    const Motion joint_minus(jdata.S() * jmodel.jointVelocitySelector(v_minus));
    w.v_minus[i] = joint_minus;
    if (parent > 0) w.v_minus[i] += M.actInv(w.v_minus[parent]);
    w.a_minus[i] = w.v_minus[i] ^ joint_minus;
    w.a_minus[i] += M.actInv(w.a_minus[parent]);

    w.a_gravity[i] = M.actInv(w.a_gravity[parent]);
  }
};

// One backward step: joint j's rows of body i's columns, then the body's columns moved
// into the parent's frame.
template <typename Model, typename W>
struct PolarizedBackward : pin::fusion::JointUnaryVisitorBase<PolarizedBackward<Model, W>> {
  typedef boost::fusion::vector<const Model&, W&, const Eigen::Index&> ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel>& jmodel,
                   pin::JointDataBase<typename JointModel::JointDataDerived>& jdata,
                   const Model& model, W& w, const Eigen::Index& column) {
    const pin::JointIndex j = jmodel.id();
    w.difference.block(jmodel.idx_v(), column, jmodel.nv(), 10) = jdata.S().transpose() * w.Y;
    if (w.with_gravity) {
      w.gravity.block(jmodel.idx_v(), column, jmodel.nv(), 4) = jdata.S().transpose() * w.Yg;
    }
    if (model.parents[j] > 0) {
      pin::forceSet::se3Action(w.liMi[j], w.Y, w.Y);
      if (w.with_gravity) pin::forceSet::se3Action(w.liMi[j], w.Yg, w.Yg);
    }
  }
};

// The polarized pass on ``model`` (arsmc_polarized): w.difference = R_P(q, v+, a) -
// R_F(q, v-, 0) and, if w.with_gravity, w.gravity = R_G(q, 0, 0), for the gravities of
// the three arms. The three evaluations share the joint placements, and the body
// regressors of the first two are subtracted before they are carried up the tree: one
// backward sweep for both (and one for gravity, on its four nonzero columns per body)
// instead of three of ten.
template <typename Model, typename Data, typename W, typename Vector>
void polarized_pass(const Model& model, Data& data, W& w, const typename W::Motion& g_plus,
                    const typename W::Motion& g_free, const typename W::Motion& g_gravity,
                    const Vector& q, const Vector& v_plus, const Vector& v_minus,
                    const Vector& a) {
  typedef typename W::Motion Motion;
  w.a_plus[0] = -g_plus;
  w.a_minus[0] = -g_free;
  w.a_gravity[0] = -g_gravity;
  typedef PolarizedForward<Model, W, Vector> Forward;
  typename Forward::ArgsType forward(model, w, q, v_plus, v_minus, a);
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(model.njoints); ++i) {
    Forward::run(model.joints[i], data.joints[i], forward);
  }
  w.difference.setZero();
  if (w.with_gravity) w.gravity.setZero();
  const Motion rest = Motion::Zero();
  typedef PolarizedBackward<Model, W> Backward;
  for (pin::JointIndex i = static_cast<pin::JointIndex>(model.njoints) - 1; i > 0; --i) {
    w.Y = pin::bodyRegressor(w.v_plus[i], w.a_plus[i]);
    w.Y -= pin::bodyRegressor(w.v_minus[i], w.a_minus[i]);
    if (w.with_gravity) w.Yg = pin::bodyRegressor(rest, w.a_gravity[i]).template leftCols<4>();
    const Eigen::Index column = 10 * (static_cast<Eigen::Index>(i) - 1);
    typename Backward::ArgsType backward(model, w, column);
    for (pin::JointIndex j = i; j > 0; j = model.parents[j]) {
      Backward::run(model.joints[j], data.joints[j], backward);
    }
  }
}

// Joint ``type`` (the numbering of arsmc_arm_create) added to ``model`` with a body of
// zero inertia (set later); false for a type its joint collection does not have: the
// continuous ones (8-11) exist in Pinocchio's default collection only, not in ArmJoints.
template <typename Model>
bool add_joint(Model& model, int type, pin::JointIndex parent,
               const typename Model::Vector3& axis, const typename Model::SE3& placement,
               const std::string& name) {
  typedef typename Model::JointCollection J;
  const auto add = [&](const auto& joint) {
    const pin::JointIndex id = model.addJoint(parent, joint, placement, name);
    model.appendBodyToJoint(id, Model::Inertia::Zero(), Model::SE3::Identity());
    return true;
  };
  switch (type) {
    case 0: return add(typename J::JointModelRX());
    case 1: return add(typename J::JointModelRY());
    case 2: return add(typename J::JointModelRZ());
    case 3: return add(typename J::JointModelRevoluteUnaligned(axis));
    case 4: return add(typename J::JointModelPX());
    case 5: return add(typename J::JointModelPY());
    case 6: return add(typename J::JointModelPZ());
    case 7: return add(typename J::JointModelPrismaticUnaligned(axis));
  }
  if constexpr (std::is_same_v<Model, pin::Model>) {
    switch (type) {
      case 8: return add(pin::JointModelRUBX());
      case 9: return add(pin::JointModelRUBY());
      case 10: return add(pin::JointModelRUBZ());
      case 11: return add(pin::JointModelRevoluteUnboundedUnaligned(axis));
    }
  }
  return false;
}

// The lane arm of scalar S rebuilt from a double arm's joints and placements (types of
// arsmc_arm_create 0-7); null for any other type.
template <typename S>
std::unique_ptr<LaneArm<S>> lane_arm(const pin::Model& source, const int* types,
                                     const double* axes) {
  auto arm = std::make_unique<LaneArm<S>>();
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(source.njoints); ++i) {
    const pin::SE3& placement = source.jointPlacements[i];
    const pin::SE3Tpl<S> at(placement.rotation().cast<S>(), placement.translation().cast<S>());
    const Eigen::Matrix<S, 3, 1> axis = Eigen::Map<const Eigen::Vector3d>(axes + 3 * (i - 1)).cast<S>();
    if (!add_joint(arm->model, types[i - 1], source.parents[i], axis, at, source.names[i])) {
      return nullptr;
    }
  }
  arm->model.gravity = source.gravity.cast<S>();
  arm->data = typename LaneArm<S>::Data(arm->model);
  arm->work.resize(arm->model);
  const Eigen::Index nq = arm->model.nq, nv = arm->model.nv;
  arm->q.setZero(nq);
  arm->v.setZero(nv);
  arm->u.setZero(nv);
  arm->a.setZero(nv);
  return arm;
}

// The double arm's inertias and armature on its lane arm.
template <typename S>
void lane_dynamics(const pin::Model& source, LaneArm<S>& arm) {
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(source.njoints); ++i) {
    const pin::Inertia& I = source.inertias[i];
    arm.model.inertias[i] = pin::InertiaTpl<S>(S(I.mass()), I.lever().cast<S>(),
                                               pin::Symmetric3Tpl<S>(I.inertia().data().cast<S>()));
  }
  arm.model.armature = source.armature.cast<S>();
  arm.data = typename LaneArm<S>::Data(arm.model);
}

// Row strides (in doubles) of ABA's arrays: q, v, tau (its rows are nv apart), ddq.
struct Strided {
  long long q, v, tau, ddq;
};

// Rows b0 .. b0 + width - 1 (``stride`` doubles apart) of n values into lanes of ``out``.
template <typename S, typename Vector>
void gather(const double* x, long long b0, long long stride, Eigen::Index n, Vector& out) {
  for (int l = 0; l < arsmc::Width<S>::value; ++l) {
    const double* row = x + (b0 + l) * stride;
    for (Eigen::Index k = 0; k < n; ++k) arsmc::lane(out[k], l) = row[k];
  }
}

// For runs b0 .. b0 + width - 1: ddq = ABA(q, v, tau) on the lane arm.
template <typename S>
void aba_lanes(LaneArm<S>& arm, long long b0, const Strided& rows, const double* q,
               const double* v, const double* tau, double* ddq) {
  const Eigen::Index nq = arm.model.nq, nv = arm.model.nv;
  gather<S>(q, b0, rows.q, nq, arm.q);
  gather<S>(v, b0, rows.v, nv, arm.v);
  gather<S>(tau, b0, rows.tau, nv, arm.u);
  const auto& out = pin::aba(arm.model, arm.data, arm.q, arm.v, arm.u, pin::Convention::WORLD);
  for (int l = 0; l < arsmc::Width<S>::value; ++l) {
    double* row = ddq + (b0 + l) * rows.ddq;
    for (Eigen::Index k = 0; k < nv; ++k) row[k] = arsmc::lane(out[k], l);
  }
}

// For runs b0 .. b0 + width - 1: the polarized pass on the lane arms of plus, free and
// gravity (the kinematics are the plus arm's; the other two give their gravities).
template <typename S>
void polarized_lanes(LaneArm<S>& plus, const LaneArm<S>& free, const LaneArm<S>* gravity,
                     long long b0, long long q_stride, const double* q, const double* v_plus,
                     const double* v_minus, const double* a, double* raw) {
  typedef typename WorkTpl<S, typename LaneArm<S>::Model>::Motion Motion;
  auto& w = plus.work;
  const Eigen::Index nq = plus.model.nq, nv = plus.model.nv, columns = w.columns;
  typename LaneArm<S>::Vector& minus = plus.u;  // v- (ABA's torque buffer, free here)
  gather<S>(q, b0, q_stride, nq, plus.q);
  gather<S>(v_plus, b0, nv, nv, plus.v);
  gather<S>(v_minus, b0, nv, nv, minus);
  gather<S>(a, b0, nv, nv, plus.a);
  w.with_gravity = gravity != nullptr;
  const Motion g_gravity = gravity != nullptr ? Motion(gravity->model.gravity) : Motion::Zero();
  polarized_pass(plus.model, plus.data, w, plus.model.gravity, free.model.gravity, g_gravity,
                 plus.q, plus.v, minus, plus.a);
  const Eigen::Index size = 3 * nv * columns;
  for (int l = 0; l < arsmc::Width<S>::value; ++l) {
    double* out = raw + (b0 + l) * size;
    for (Eigen::Index r = 0; r < nv; ++r) {
      for (Eigen::Index c = 0; c < columns; ++c) {
        out[r * columns + c] = arsmc::lane(w.difference(r, c), l);
        out[(nv + r) * columns + c] = 0.0;
        if (gravity != nullptr) out[(2 * nv + r) * columns + c] = arsmc::lane(w.gravity(r, c), l);
      }
    }
  }
}

}  // namespace

extern "C" {

// The interface's version: arsmc/native.py loads a library only if it matches (a stale
// build from another version of this file is ignored, not called).
int arsmc_abi_version() { return 5; }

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
    if (!add_joint(arm->model, types[i], parent, Eigen::Vector3d(axis), placement, name)) {
      delete arm;
      return nullptr;
    }
  }
  arm->model.gravity.linear(Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(gravity)));
  arm->data = pin::Data(arm->model);
  arm->work.resize(arm->model);
  arm->wide = lane_arm<Wide>(arm->model, types, axes);
  arm->one = lane_arm<arsmc::Lanes1>(arm->model, types, axes);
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
  if (arm->wide) lane_dynamics(arm->model, *arm->wide);
  if (arm->one) lane_dynamics(arm->model, *arm->one);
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

// The polarization identity's regressor for one run in one pass (polarized_pass):
// raw[0] = R_P(q, v+, a) - R_F(q, v-, 0), raw[1] = 0 and, if ``gravity`` is not NULL,
// raw[2] = R_G(q, 0, 0); the same numbers as the difference of
// arsmc_regressor_triples' first two slots, to round-off.
void arsmc_polarized(void* plus, void* free, void* gravity, const double* q,
                     const double* v_plus, const double* v_minus, const double* a, double* raw) {
  auto* P = static_cast<Arm*>(plus);
  auto* F = static_cast<Arm*>(free);
  auto* G = static_cast<Arm*>(gravity);
  const pin::Model& model = P->model;
  Work& w = P->work;
  const Eigen::Index nq = model.nq, nv = model.nv, columns = w.columns;
  const ConstVector q_(q, nq), plus_(v_plus, nv), minus_(v_minus, nv), a_(a, nv);
  w.with_gravity = G != nullptr;
  const pin::Motion g_gravity = G != nullptr ? G->model.gravity : pin::Motion::Zero();
  polarized_pass(model, P->data, w, model.gravity, F->model.gravity, g_gravity, q_, plus_,
                 minus_, a_);
  Eigen::Map<RowMajor>(raw, nv, columns) = w.difference;
  Eigen::Map<RowMajor>(raw + nv * columns, nv, columns).setZero();
  if (G != nullptr) Eigen::Map<RowMajor>(raw + 2 * nv * columns, nv, columns) = w.gravity;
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

// Interface 5: the lane entry points of the continuous compiled loop (lanes.hpp): kWidth
// runs at a time on Wide arms and the rest one at a time on Lanes1 arms, the same
// arithmetic per run: a run gives the same bits alone or in a batch of any size.

// The runs of one call on lanes (kWidth) if the arm has lane arms (every joint revolute
// or prismatic), else 0.
int arsmc_lanes(void* handle) {
  const auto* arm = static_cast<Arm*>(handle);
  return arm->wide && arm->one ? kWidth : 0;
}

// For every run b of ``batch``: ddq[b] = ABA(q[b], v[b], tau[b]) (WORLD convention).
// Row b of q starts at q + b * q_stride (likewise v, ddq), so the rows can be a state
// array's columns; tau is (batch, nv). Only for an arm with lane arms.
void arsmc_aba_lanes(void* handle, long long batch, const double* q, long long q_stride,
                     const double* v, long long v_stride, const double* tau, double* ddq,
                     long long ddq_stride) {
  auto* arm = static_cast<Arm*>(handle);
  const Strided rows{q_stride, v_stride, static_cast<long long>(arm->model.nv), ddq_stride};
  long long b = 0;
  for (; b + kWidth <= batch; b += kWidth) aba_lanes(*arm->wide, b, rows, q, v, tau, ddq);
  for (; b < batch; ++b) aba_lanes(*arm->one, b, rows, q, v, tau, ddq);
}

// arsmc_polarized for every run b of ``batch`` on the lane arms; row b of q starts at
// q + b * q_stride, the other arrays as arsmc_regressor_triples'. Only for arms with lane
// arms.
void arsmc_polarized_lanes(void* plus, void* free, void* gravity, long long batch,
                           const double* q, long long q_stride, const double* v_plus,
                           const double* v_minus, const double* a, double* raw) {
  auto* P = static_cast<Arm*>(plus);
  auto* F = static_cast<Arm*>(free);
  auto* G = static_cast<Arm*>(gravity);
  long long b = 0;
  for (; b + kWidth <= batch; b += kWidth) {
    polarized_lanes(*P->wide, *F->wide, G != nullptr ? G->wide.get() : nullptr, b, q_stride, q,
                    v_plus, v_minus, a, raw);
  }
  for (; b < batch; ++b) {
    polarized_lanes(*P->one, *F->one, G != nullptr ? G->one.get() : nullptr, b, q_stride, q,
                    v_plus, v_minus, a, raw);
  }
}

}  // extern "C"
