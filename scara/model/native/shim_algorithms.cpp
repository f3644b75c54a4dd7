// The shim's algorithms (see shim_model.cpp): each a call of Pinocchio's explicitly
// instantiated algorithm on the handle's model and data.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "shim.hpp"

using namespace scara_shim;

extern "C" {

// ddq = ABA(q, v, tau) in the WORLD convention (which leaves the joint placements in data).
int scara_aba(void *h, const double *q, const double *v, const double *tau, double *ddq) {
  Handle &m = H(h);
  const int n = m.model.nv;
  VecOut(ddq, n) = pin::aba(m.model, m.data, CRef(Vec(q, m.model.nq)), CRef(Vec(v, n)),
                            CRef(Vec(tau, n)), pin::Convention::WORLD);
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
  pin::forwardKinematics(m.model, m.data, CRef(Vec(q, m.model.nq)));
  placement_out(pin::updateFramePlacement(m.model, m.data, m.frame), M);
  return 0;
}

int scara_rnea(void *h, const double *q, const double *v, const double *a, double *tau) {
  Handle &m = H(h);
  const int n = m.model.nv;
  VecOut(tau, n) =
      pin::rnea(m.model, m.data, CRef(Vec(q, m.model.nq)), CRef(Vec(v, n)), CRef(Vec(a, n)));
  return 0;
}

int scara_nle(void *h, const double *q, const double *v, double *out) {
  Handle &m = H(h);
  const int n = m.model.nv;
  VecOut(out, n) =
      pin::nonLinearEffects(m.model, m.data, CRef(Vec(q, m.model.nq)), CRef(Vec(v, n)));
  return 0;
}

int scara_gravity(void *h, const double *q, double *out) {
  Handle &m = H(h);
  VecOut(out, m.model.nv) =
      pin::computeGeneralizedGravity(m.model, m.data, CRef(Vec(q, m.model.nq)));
  return 0;
}

// B(q) as pinocchio.crba leaves it in data.M (the upper triangle; LOCAL convention), nv x nv.
int scara_crba(void *h, const double *q, double *B) {
  Handle &m = H(h);
  const int n = m.model.nv;
  MatOut(B, n, n) = pin::crba(m.model, m.data, CRef(Vec(q, m.model.nq)));
  return 0;
}

// The joint torque regressor Y_0(q, v, a), nv x 10 njoints.
int scara_regressor(void *h, const double *q, const double *v, const double *a, double *Y) {
  Handle &m = H(h);
  const int n = m.model.nv;
  m.q = Vec(q, m.model.nq);
  m.v = Vec(v, n);
  m.a = Vec(a, n);
  const auto &R = pin::computeJointTorqueRegressor(m.model, m.data, m.q, m.v, m.a);
  MatOut(Y, R.rows(), R.cols()) = R;
  return 0;
}

// The frame's Jacobian J (6 x nv, LOCAL_WORLD_ALIGNED) and its placement M (4 x 4) at q, from
// computeFrameJacobian (forward kinematics up to the frame's joint), as
// pinocchio.computeFrameJacobian and data.oMf then.
int scara_frame_jacobian(void *h, const double *q, double *J, double *M) {
  Handle &m = H(h);
  m.q = Vec(q, m.model.nq);
  m.J.setZero();
  pin::computeFrameJacobian(m.model, m.data, m.q, m.frame, pin::LOCAL_WORLD_ALIGNED, m.J);
  MatOut(J, 6, m.model.nv) = m.J;
  placement_out(m.data.oMf[m.frame], M);
  return 0;
}

// The frame's Jacobian J (6 x nv), its time variation dJ (6 x nv), both LOCAL_WORLD_ALIGNED,
// and its placement M (4 x 4), from one pass of computeJointJacobiansTimeVariation.
int scara_frame_jacobians(void *h, const double *q, const double *v, double *J, double *dJ,
                          double *M) {
  Handle &m = H(h);
  const int n = m.model.nv;
  pin::computeJointJacobiansTimeVariation(m.model, m.data, CRef(Vec(q, m.model.nq)),
                                          CRef(Vec(v, n)));
  m.J.setZero();
  m.dJ.setZero();
  pin::getFrameJacobian(m.model, m.data, m.frame, pin::LOCAL_WORLD_ALIGNED, J6Ref(m.J));
  pin::getFrameJacobianTimeVariation(m.model, m.data, m.frame, pin::LOCAL_WORLD_ALIGNED,
                                     J6Ref(m.dJ));
  MatOut(J, 6, n) = m.J;
  MatOut(dJ, 6, n) = m.dJ;
  placement_out(m.data.oMf[m.frame], M);
  return 0;
}

}  // extern "C"
