// The reference for benchmarks/run.py: the seed runs' closed loop written in C++ against the
// same Pinocchio library, allocation-free: the law (robust or computed torque, PD with
// gravity, Slotine-Li adaptive, operational-space inverse dynamics with integral action and
// its anti-windup), the plant's saturation, RK4 with four ABA (WORLD) and the Coulomb and
// viscous friction, one frame placement per step, the state and pose logged.
#include <chrono>
#include <cmath>
#include <string>

#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>

namespace pin = pinocchio;
using Vec = Eigen::VectorXd;
using Map = Eigen::Map<const Eigen::VectorXd>;

static inline double sgn(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

// An angle to (-pi, pi]: pi - (pi - a) mod 2 pi, the modulo taking the divisor's sign (as
// Python's, and scara.core.kernels.wrap).
static inline double wrap(double a) {
  const double two_pi = 2.0 * M_PI, b = M_PI - a;
  double r = std::fmod(b, two_pi);
  if (r != 0.0) {
    if (r < 0.0) r += two_pi;
  } else {
    r = 0.0;
  }
  return M_PI - r;
}

// x with A x = b, A 4 x 4: Gaussian elimination with partial pivoting in the workspace
// M = [A | b | x] (scara.core.kernels.eliminate, the same operations in the same order).
static void solve4(Eigen::Matrix<double, 4, 6, Eigen::RowMajor> &M, double *x) {
  const int n = 4, m = 1;
  for (int c = 0; c < n; ++c) {
    int p = c;
    for (int r = c + 1; r < n; ++r)
      if (std::abs(M(r, c)) > std::abs(M(p, c))) p = r;
    if (p != c)
      for (int j = 0; j < n + m; ++j) std::swap(M(c, j), M(p, j));
    for (int r = c + 1; r < n; ++r) {
      const double f = M(r, c) / M(c, c);
      for (int j = c + 1; j < n + m; ++j) M(r, j) -= f * M(c, j);
    }
  }
  for (int i = n - 1; i >= 0; --i) {
    double s = M(i, n);
    for (int j = i + 1; j < n; ++j) s -= M(i, j) * M(j, n + m);
    M(i, n + m) = s / M(i, i);
  }
  for (int i = 0; i < n; ++i) x[i] = M(i, n + m);
}

extern "C" {
// law: 0 robust / computed torque (rho = 0), 1 PD with gravity, 2 Slotine-Li adaptive,
// 3 operational space (nv = 4). R: n x 3 nv, [q_d, dq_d, ddq_d] (law 3: [x_d, xdot_d,
// xddot_d]); S0: the initial [q; dq]; P: the law's numbers (see below); plant friction fv, fc
// and effort limit lim; Q, H: n x nv and n x 16 logs. Returns the loop's seconds, or -1 - k
// when law 3 stops at step k, J_A singular.
double bench_run(const char *plant_text, const char *model_text, long frame, int law, int n,
                 double dt, const double *R, const double *S0, const double *P,
                 const double *fv_model, const double *fv, const double *fc, const double *lim,
                 double *Q, double *H) {
  pin::Model pm, m;
  pm.loadFromString(std::string(plant_text));
  m.loadFromString(std::string(model_text));
  pin::Data pd(pm), md(m);
  const int nv = pm.nv;
  const int npar = 10 * (m.njoints - 1) + 2 * nv;
  const int nin = 10 * (m.njoints - 1);
  Vec q = Map(S0, nv), dq = Map(S0 + nv, nv), tau(nv), tn(nv), y(nv), e(nv), de(nv), z(nv);
  Vec q2(nv), v2(nv), q3(nv), v3(nv), q4(nv), v4(nv), a1(nv), a2(nv), a3(nv), a4(nv);
  Vec dq_r(nv), ddq_r(nv), sigma(nv), vp(nv), vm(nv), hd(nv), zero = Vec::Zero(nv);
  Vec pi(npar), u(nv);
  Eigen::MatrixXd Y(nv, npar), Yp(nv, nin), Ym(nv, nin);
  Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>
      DtQ(P + 2 * nv + 2, nv, 2 * nv);
  const double *kp = P, *kd = P + nv;
  if (law == 2) pi = Map(P + 2 * nv + npar, npar);
  // law 3: P = [KP (4 x 4), KD (4 x 4), KI (4), heading (4), a1 a2, sin_min, the anti-windup's
  // limits (4)], as scara.motion.control.operational_space's constants and workspace
  using Mat46 = Eigen::Matrix<double, 6, Eigen::Dynamic>;
  Mat46 J6 = Mat46::Zero(6, nv), dJ6 = Mat46::Zero(6, nv);
  Eigen::Matrix<double, 4, 4> JA;
  Eigen::Matrix<double, 4, 6, Eigen::RowMajor> M;
  double xe[4], ex[4], edot[4], integral[4] = {0, 0, 0, 0}, acc[4];
  static const int rows[4] = {0, 1, 2, 5};  // vx, vy, vz, wz
  bool held_before = false;  // the plant applied another torque than the one commanded
  const double c = 1.0 / (2.0 * std::sqrt(2.0));
  auto net = [&](const Vec &v, Vec &out) {
    for (int i = 0; i < nv; ++i) out[i] = tau[i] - (fv[i] * v[i] + fc[i] * sgn(v[i]));
  };
  auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < n; ++k) {
    const double *r = R + 3 * nv * k;
    for (int i = 0; law != 3 && i < nv; ++i) {
      e[i] = r[i] - q[i];
      de[i] = r[nv + i] - dq[i];
    }
    if (law == 0) {
      const double rho = P[2 * nv], eps = P[2 * nv + 1];
      z.noalias() = DtQ.leftCols(nv) * e;
      z.noalias() += DtQ.rightCols(nv) * de;
      const double g = rho / std::max(z.norm(), eps);
      for (int i = 0; i < nv; ++i) y[i] = r[2 * nv + i] + (kp[i] * e[i] + kd[i] * de[i]) + g * z[i];
      tau = pin::rnea(m, md, q, dq, y);
      for (int i = 0; i < nv; ++i) tau[i] += fv_model[i] * dq[i];
    } else if (law == 1) {
      const Vec &g = pin::computeGeneralizedGravity(m, md, q);
      for (int i = 0; i < nv; ++i) tau[i] = (kp[i] * e[i] + kd[i] * de[i]) + g[i];
    } else if (law == 2) {
      const double *lam = P, *kdv = P + nv, *dtg = P + 2 * nv;
      for (int i = 0; i < nv; ++i) {
        dq_r[i] = r[nv + i] + lam[i] * e[i];
        ddq_r[i] = r[2 * nv + i] + lam[i] * de[i];
        sigma[i] = dq_r[i] - dq[i];
        vp[i] = (dq[i] + dq_r[i]) * c;
        vm[i] = 0.5 * (dq[i] - dq_r[i]);
        hd[i] = 0.5 * ddq_r[i];
      }
      Yp = pin::computeJointTorqueRegressor(m, md, q, vp, hd);
      Ym = pin::computeJointTorqueRegressor(m, md, q, vm, zero);
      Y.setZero();
      Y.leftCols(nin) = 2.0 * Yp - Ym;
      for (int i = 0; i < nv; ++i) {
        Y(i, nin + i) = ddq_r[i];
        Y(i, nin + nv + i) = dq_r[i];
      }
      u.noalias() = Y * pi;
      for (int i = 0; i < nv; ++i) tau[i] = u[i] + kdv[i] * sigma[i];
      pi.noalias() += (Y.transpose() * sigma).cwiseProduct(Map(dtg, npar));
    } else {
      const double *KP = P, *KD = P + 16, *KI = P + 32, *hc = P + 36, *alim = P + 42;
      const double a1a2 = P[40], sin_min = P[41];
      pin::computeJointJacobiansTimeVariation(m, md, q, dq);
      pin::getFrameJacobian(m, md, frame, pin::LOCAL_WORLD_ALIGNED, J6);
      pin::getFrameJacobianTimeVariation(m, md, frame, pin::LOCAL_WORLD_ALIGNED, dJ6);
      for (int a = 0; a < 4; ++a)
        for (int j = 0; j < 4; ++j) JA(a, j) = J6(rows[a], j);
      // the pose (scara.model.forward.pose_from_homogeneous) and its error, wrapped
      const pin::SE3 &oM = md.oMf[frame];
      const double phi_lin = hc[0] + hc[1] * q[0] + hc[2] * q[1] + hc[3] * q[3];
      for (int a = 0; a < 3; ++a) xe[a] = oM.translation()[a];
      xe[3] = phi_lin + wrap(std::atan2(oM.rotation()(1, 0), oM.rotation()(0, 0)) - phi_lin);
      for (int a = 0; a < 4; ++a) ex[a] = r[a] - xe[a];
      ex[3] = wrap(ex[3]);
      const double s = std::abs(JA(0, 0) * JA(1, 1) - JA(0, 1) * JA(1, 0)) / a1a2;
      if (s < sin_min) return -1.0 - k;
      // y = J_A^-1 (xddot_d + KD edot + KP e + KI integral - Jdot_A dq), edot = xdot_d - J_A dq
      for (int a = 0; a < 4; ++a) {
        double J_dq = 0.0;
        for (int j = 0; j < 4; ++j) J_dq += JA(a, j) * dq[j];
        edot[a] = r[4 + a] - J_dq;
      }
      for (int a = 0; a < 4; ++a) {
        double KD_edot = 0.0, KP_e = 0.0, Jdot_dq = 0.0;
        for (int j = 0; j < 4; ++j) {
          KD_edot += KD[4 * a + j] * edot[j];
          KP_e += KP[4 * a + j] * ex[j];
          Jdot_dq += dJ6(rows[a], j) * dq[j];
        }
        M(a, 4) = r[8 + a] + KD_edot + KP_e + KI[a] * integral[a] - Jdot_dq;
        for (int j = 0; j < 4; ++j) M(a, j) = JA(a, j);
      }
      solve4(M, acc);
      for (int a = 0; a < 4; ++a) y[a] = acc[a];
      tau = pin::rnea(m, md, q, dq, y);
      bool advance = !held_before;
      for (int i = 0; i < nv; ++i) {
        tau[i] += fv_model[i] * dq[i];
        if (std::abs(tau[i]) > alim[i]) advance = false;
      }
      if (advance)
        for (int a = 0; a < 4; ++a) integral[a] = integral[a] + dt * ex[a];
      held_before = false;
      for (int i = 0; i < nv; ++i) held_before |= std::abs(tau[i]) > lim[i];
    }
    for (int i = 0; i < nv; ++i) tau[i] = std::min(lim[i], std::max(-lim[i], tau[i]));
    net(dq, tn);
    a1 = pin::aba(pm, pd, q, dq, tn, pin::Convention::WORLD);
    Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(H + 16 * k) =
        pin::updateFramePlacement(pm, pd, frame).toHomogeneousMatrix();
    for (int i = 0; i < nv; ++i) Q[nv * k + i] = q[i];
    if (k == n - 1) break;
    const double h = dt, hh = 0.5 * h;
    q2 = q + hh * dq; v2 = dq + hh * a1; net(v2, tn);
    a2 = pin::aba(pm, pd, q2, v2, tn, pin::Convention::WORLD);
    q3 = q + hh * v2; v3 = dq + hh * a2; net(v3, tn);
    a3 = pin::aba(pm, pd, q3, v3, tn, pin::Convention::WORLD);
    q4 = q + h * v3; v4 = dq + h * a3; net(v4, tn);
    a4 = pin::aba(pm, pd, q4, v4, tn, pin::Convention::WORLD);
    q += (h / 6.0) * (dq + 2.0 * v2 + 2.0 * v3 + v4);
    dq += (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}
