// The shim's shared declarations: the model handle and the array views (see shim_model.cpp).
#pragma once

#include <pinocchio/multibody.hpp>

namespace scara_shim {
namespace pin = pinocchio;
using Vec = Eigen::Map<const Eigen::VectorXd>;
using VecOut = Eigen::Map<Eigen::VectorXd>;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatOut = Eigen::Map<RowMat>;
// The argument types Pinocchio instantiates explicitly: called with these, the algorithms'
// code is libpinocchio's own (the shim compiles none of them, and builds in a minute or two).
using CRef = Eigen::Ref<const Eigen::VectorXd>;
using J6Ref = Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>>;

struct Handle {
  pin::Model model;
  pin::Data data;
  pin::FrameIndex frame;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J, dJ;
  Eigen::VectorXd q, v, a;  // the regressor's instantiation takes plain vectors
};

inline Handle &H(void *h) { return *static_cast<Handle *>(h); }

inline void placement_out(const pin::SE3 &M, double *out) {
  MatOut(out, 4, 4) = M.toHomogeneousMatrix();
}
}  // namespace scara_shim
