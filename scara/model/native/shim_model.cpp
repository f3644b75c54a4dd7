// A C ABI over Pinocchio's rigid-body algorithms on one model handle, for Numba.
//
// Every function takes the handle (a model and its data) and C-contiguous float64 arrays
// (matrices row-major), and returns 0. The model is the Python one, deserialised from
// pinocchio.Model.saveToString(), so both hold the same numbers. Built at first use by
// scara.model.native against the pinocchio that the Python package imports, as two
// translation units compiled side by side: this one (the handle, through Boost's
// serialization) and shim_algorithms.cpp (the algorithms).
#include <cstring>
#include <string>

#include <pinocchio/serialization.hpp>

#include "shim.hpp"

using namespace scara_shim;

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
    h->q.setZero(h->model.nq);
    h->v.setZero(h->model.nv);
    h->a.setZero(h->model.nv);
    return h;
  } catch (const std::exception &e) {
    std::strncpy(err, e.what(), err_len - 1);
    return nullptr;
  }
}

void scara_model_free(void *h) { delete static_cast<Handle *>(h); }

long scara_model_nv(void *h) { return H(h).model.nv; }

}  // extern "C"
