// Element-wise application of a scalar law over NumPy-broadcast float64 arrays.
//
// apply(law, inputs) takes K arrays of any shapes and strides (a stride may be 0, as in the
// views np.broadcast_to makes), broadcasts their shapes by NumPy's rule (right-aligned,
// a dimension of 1 stretches), and returns law(x0[i], ..., x{K-1}[i]) for every element i
// of the broadcast shape, in a new C-ordered array.  This is the loop a NumPy ufunc runs,
// without the dtype machinery: float64 only.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace drill_core {

// A read-only strided view of a float64 array: data, shape and strides (in elements).
struct StridedView {
    const double* data;
    std::vector<std::size_t> shape;
    std::vector<std::int64_t> strides;
};

inline std::string shape_text(const std::vector<std::size_t>& shape) {
    std::string s = "(";
    for (std::size_t d = 0; d < shape.size(); ++d) {
        s += std::to_string(shape[d]);
        if (shape.size() == 1 || d + 1 < shape.size()) s += ",";
        if (d + 1 < shape.size()) s += " ";
    }
    return s + ")";
}

// The broadcast shape of the views (std::invalid_argument when they do not broadcast).
template <std::size_t K>
std::vector<std::size_t> broadcast_shape(const std::array<StridedView, K>& in) {
    std::size_t ndim = 0;
    for (const auto& v : in) ndim = v.shape.size() > ndim ? v.shape.size() : ndim;
    std::vector<std::size_t> shape(ndim, 1);
    for (const auto& v : in) {
        const std::size_t off = ndim - v.shape.size();
        for (std::size_t d = 0; d < v.shape.size(); ++d) {
            const std::size_t s = v.shape[d];
            if (s == 1) continue;
            if (shape[off + d] == 1) {
                shape[off + d] = s;
            } else if (shape[off + d] != s) {
                std::string msg = "operands could not be broadcast together with shapes";
                for (const auto& w : in) msg += " " + shape_text(w.shape);
                throw std::invalid_argument(msg);
            }
        }
    }
    return shape;
}

// out[i] = law(in[0][i], ..., in[K-1][i]) over the broadcast shape; out holds its element count.
template <std::size_t K, class Law>
void apply_broadcast(Law law, const std::array<StridedView, K>& in, const std::vector<std::size_t>& shape,
                     double* out) {
    const std::size_t ndim = shape.size();
    std::size_t n = 1;
    for (std::size_t s : shape) n *= s;
    if (n == 0) return;
    // strides of every input over the broadcast shape (0 along stretched or missing dimensions)
    std::vector<std::int64_t> st(K * (ndim ? ndim : 1), 0);
    for (std::size_t k = 0; k < K; ++k) {
        const std::size_t off = ndim - in[k].shape.size();
        for (std::size_t d = 0; d < in[k].shape.size(); ++d)
            st[k * ndim + off + d] = in[k].shape[d] == 1 ? 0 : in[k].strides[d];
    }
    const std::size_t inner = ndim ? shape[ndim - 1] : 1;
    const std::size_t outer = n / inner;
    std::vector<std::size_t> idx(ndim ? ndim : 1, 0);
    std::array<const double*, K> row{};
    std::array<std::int64_t, K> step{};
    for (std::size_t k = 0; k < K; ++k) step[k] = ndim ? st[k * ndim + ndim - 1] : 0;
    for (std::size_t r = 0; r < outer; ++r) {
        for (std::size_t k = 0; k < K; ++k) {
            std::int64_t o = 0;
            for (std::size_t d = 0; d + 1 < ndim; ++d) o += static_cast<std::int64_t>(idx[d]) * st[k * ndim + d];
            row[k] = in[k].data + o;
        }
        for (std::size_t j = 0; j < inner; ++j) {
            std::array<double, K> x;
            for (std::size_t k = 0; k < K; ++k) x[k] = row[k][static_cast<std::int64_t>(j) * step[k]];
            *out++ = std::apply(law, x);
        }
        // next index over the outer dimensions (last outer dimension fastest)
        for (std::size_t d = ndim >= 1 ? ndim - 1 : 0; d-- > 0;) {
            if (++idx[d] < shape[d]) break;
            idx[d] = 0;
        }
    }
}

}  // namespace drill_core
