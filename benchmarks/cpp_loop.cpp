// The reference for benchmarks/run.py: the seed runs' closed loop written in C++ against the
// same Pinocchio library, allocation-free: the law (robust or computed torque, PD with
// gravity, Slotine-Li adaptive), the plant's saturation, RK4 with four ABA (WORLD) and the
// Coulomb and viscous friction, one frame placement per step, the state and pose logged.
#include <chrono>
#include <cmath>
#include <string>

#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/frames.hpp>

namespace pin = pinocchio;
using Vec = Eigen::VectorXd;
using Map = Eigen::Map<const Eigen::VectorXd>;

static inline double sgn(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

extern "C" {
// law: 0 robust / computed torque (rho = 0), 1 PD with gravity, 2 Slotine-Li adaptive.
// R: n x 3 nv [q_d, dq_d, ddq_d]; P: the law's numbers (see below); plant friction fv, fc
// and effort limit lim; Q, H: n x nv and n x 16 logs. Returns the loop's seconds.
double bench_run(const char *plant_text, const char *model_text, long frame, int law, int n,
                 double dt, const double *R, const double *P, const double *fv_model,
                 const double *fv, const double *fc, const double *lim, double *Q, double *H) {
  pin::Model pm, m;
  pm.loadFromString(std::string(plant_text));
  m.loadFromString(std::string(model_text));
  pin::Data pd(pm), md(m);
  const int nv = pm.nv;
  const int npar = 10 * (m.njoints - 1) + 2 * nv;
  const int nin = 10 * (m.njoints - 1);
  Vec q = Map(R, nv), dq = Map(R + nv, nv), tau(nv), tn(nv), y(nv), e(nv), de(nv), z(nv);
  Vec q2(nv), v2(nv), q3(nv), v3(nv), q4(nv), v4(nv), a1(nv), a2(nv), a3(nv), a4(nv);
  Vec dq_r(nv), ddq_r(nv), sigma(nv), vp(nv), vm(nv), hd(nv), zero = Vec::Zero(nv);
  Vec pi(npar), u(nv);
  Eigen::MatrixXd Y(nv, npar), Yp(nv, nin), Ym(nv, nin);
  Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>
      DtQ(P + 2 * nv + 2, nv, 2 * nv);
  const double *kp = P, *kd = P + nv;
  if (law == 2) pi = Map(P + 2 * nv + npar, npar);
  const double c = 1.0 / (2.0 * std::sqrt(2.0));
  auto net = [&](const Vec &v, Vec &out) {
    for (int i = 0; i < nv; ++i) out[i] = tau[i] - (fv[i] * v[i] + fc[i] * sgn(v[i]));
  };
  auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < n; ++k) {
    const double *r = R + 3 * nv * k;
    for (int i = 0; i < nv; ++i) {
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
    } else {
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
