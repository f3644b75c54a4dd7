// A C ABI over Pinocchio's rigid-body algorithms on one model handle, for Numba.
//
// Every function takes the handle (a model and its data) and C-contiguous float64 arrays
// (matrices row-major), and returns 0. The model is the Python one, deserialised from
// pinocchio.Model.saveToString(), so both hold the same numbers. Built at first use by
// scara.model.native against the pinocchio that the Python package imports.
#include <cstring>
#include <sstream>
#include <string>

#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/frames.hpp>

namespace pin = pinocchio;
using Vec = Eigen::Map<const Eigen::VectorXd>;
using VecOut = Eigen::Map<Eigen::VectorXd>;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatOut = Eigen::Map<RowMat>;

namespace {
struct Handle {
  pin::Model model;
  pin::Data data;
  pin::FrameIndex frame;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J, dJ;
};

inline Handle &H(void *h) { return *static_cast<Handle *>(h); }

void placement_out(const pin::SE3 &M, double *out) {
  MatOut(out, 4, 4) = M.toHomogeneousMatrix();
}
}  // namespace

extern "C" {

const char *scara_pinocchio_version() { return PINOCCHIO_VERSION; }

// A handle from the text of Model.saveToString() and the end-effector frame's index; NULL
// (and the reason in err, at most err_len bytes) on failure.
void *scara_model_new(const char *text, long frame, char *err, long err_len) {
  try {
    auto *h = new Handle();
    h->model.loadFromString(std::string(text));
    if (frame < 0 || frame >= static_cast<long>(h->model.nframes)) {
      delete h;
      std::strncpy(err, "frame index out of range", err_len - 1);
      return nullptr;
    }
    h->data = pin::Data(h->model);
    h->frame = static_cast<pin::FrameIndex>(frame);
    h->J.setZero(6, h->model.nv);
    h->dJ.setZero(6, h->model.nv);
    return h;
  } catch (const std::exception &e) {
    std::strncpy(err, e.what(), err_len - 1);
    return nullptr;
  }
}

void scara_model_free(void *h) { delete static_cast<Handle *>(h); }

long scara_model_nv(void *h) { return H(h).model.nv; }

// ddq = ABA(q, v, tau) in the WORLD convention (which leaves the joint placements in data).
int scara_aba(void *h, const double *q, const double *v, const double *tau, double *ddq) {
  Handle &m = H(h);
  const int n = m.model.nv;
  VecOut(ddq, n) = pin::aba(m.model, m.data, Vec(q, m.model.nq), Vec(v, n), Vec(tau, n),
                            pin::Convention::WORLD);
  return 0;
}

// The end-effector frame's placement from the joint placements in data (after ABA), 4 x 4.
int scara_frame_placement(void *h, double *M) {
  Handle &m = H(h);
  placement_out(pin::updateFramePlacement(m.model, m.data, m.frame), M);
  return 0;
}

// Forward kinematics at q, then the frame's placement, 4 x 4.
int scara_placement(void *h, const double *q, double *M) {
  Handle &m = H(h);
  pin::forwardKinematics(m.model, m.data, Vec(q, m.model.nq));
  placement_out(pin::updateFramePlacement(m.model, m.data, m.frame), M);
  return 0;
}

int scara_rnea(void *h, const double *q, const double *v, const double *a, double *tau) {
  Handle &m = H(h);
  const int n = m.model.nv;
  VecOut(tau, n) = pin::rnea(m.model, m.data, Vec(q, m.model.nq), Vec(v, n), Vec(a, n));
  return 0;
}

int scara_nle(void *h, const double *q, const double *v, double *out) {
  Handle &m = H(h);
  const int n = m.model.nv;
  VecOut(out, n) = pin::nonLinearEffects(m.model, m.data, Vec(q, m.model.nq), Vec(v, n));
  return 0;
}

int scara_gravity(void *h, const double *q, double *out) {
  Handle &m = H(h);
  VecOut(out, m.model.nv) = pin::computeGeneralizedGravity(m.model, m.data, Vec(q, m.model.nq));
  return 0;
}

// B(q) as pinocchio.crba leaves it in data.M (the upper triangle; LOCAL convention), nv x nv.
int scara_crba(void *h, const double *q, double *B) {
  Handle &m = H(h);
  const int n = m.model.nv;
  MatOut(B, n, n) = pin::crba(m.model, m.data, Vec(q, m.model.nq));
  return 0;
}

// The joint torque regressor Y_0(q, v, a), nv x 10 njoints.
int scara_regressor(void *h, const double *q, const double *v, const double *a, double *Y) {
  Handle &m = H(h);
  const int n = m.model.nv;
  const auto &R = pin::computeJointTorqueRegressor(m.model, m.data, Vec(q, m.model.nq),
                                                   Vec(v, n), Vec(a, n));
  MatOut(Y, R.rows(), R.cols()) = R;
  return 0;
}

// The frame's Jacobian J (6 x nv), its time variation dJ (6 x nv), both LOCAL_WORLD_ALIGNED,
// and its placement M (4 x 4), from one pass of computeJointJacobiansTimeVariation.
int scara_frame_jacobians(void *h, const double *q, const double *v, double *J, double *dJ,
                          double *M) {
  Handle &m = H(h);
  const int n = m.model.nv;
  pin::computeJointJacobiansTimeVariation(m.model, m.data, Vec(q, m.model.nq), Vec(v, n));
  m.J.setZero();
  m.dJ.setZero();
  pin::getFrameJacobian(m.model, m.data, m.frame, pin::LOCAL_WORLD_ALIGNED, m.J);
  pin::getFrameJacobianTimeVariation(m.model, m.data, m.frame, pin::LOCAL_WORLD_ALIGNED, m.dJ);
  MatOut(J, 6, n) = m.J;
  MatOut(dJ, 6, n) = m.dJ;
  placement_out(m.data.oMf[m.frame], M);
  return 0;
}

}  // extern "C"
