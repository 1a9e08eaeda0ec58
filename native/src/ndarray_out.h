// Hands a std::vector to Python as a numpy array without copying (the array owns it).
#pragma once
#include <nanobind/ndarray.h>
#include <vector>

namespace hyvol {

template <typename T>
nanobind::ndarray<nanobind::numpy, T> to_numpy(std::vector<T> &&v, std::initializer_list<size_t> shape) {
    auto *owned = new std::vector<T>(std::move(v));
    nanobind::capsule owner(owned, [](void *p) noexcept { delete static_cast<std::vector<T> *>(p); });
    return nanobind::ndarray<nanobind::numpy, T>(owned->data(), shape, owner);
}

}  // namespace hyvol
