// drill_env._core: the nanobind module of the compiled physics core.
//
// Today it holds the paper law's bit-rock force laws (drill_core/bit_rock.hpp) as vectorised
// functions in the submodule `bit_rock`: each takes float64 NumPy arrays (any shapes that
// broadcast, any strides, 0-d for scalars) and returns a new float64 array of the broadcast
// shape.  drill_env/core.py is the Python face (it converts scalars and lists to arrays).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <array>
#include <cstddef>
#include <stdexcept>
#include <type_traits>
#include <utility>
#include <vector>

#include "drill_core/bit_rock.hpp"
#include "drill_core/broadcast.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using InArray = nb::ndarray<const double, nb::device::cpu>;
using OutArray = nb::ndarray<nb::numpy, double>;

drill_core::StridedView view_of(const InArray& a) {
    drill_core::StridedView v{a.data(), {}, {}};
    for (std::size_t d = 0; d < a.ndim(); ++d) {
        v.shape.push_back(a.shape(d));
        v.strides.push_back(a.stride(d));
    }
    return v;
}

template <std::size_t K, class Law>
OutArray vectorised_call(Law law, const std::array<InArray, K>& arrays) {
    std::array<drill_core::StridedView, K> views;
    for (std::size_t k = 0; k < K; ++k) views[k] = view_of(arrays[k]);
    std::vector<std::size_t> shape;
    try {
        shape = drill_core::broadcast_shape(views);
    } catch (const std::invalid_argument& e) {
        throw nb::value_error(e.what());
    }
    std::size_t n = 1;
    for (std::size_t s : shape) n *= s;
    double* out = new double[n ? n : 1];
    nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<double*>(p); });
    {
        nb::gil_scoped_release release;
        drill_core::apply_broadcast(law, views, shape, out);
    }
    return OutArray(out, shape.size(), shape.data(), owner);
}

// A scalar law double(double, ..., double) as a function of as many arrays.
template <class... Args>
auto vectorised(double (*law)(Args...)) {
    return [law](std::conditional_t<true, InArray, Args>... arrays) {
        return vectorised_call<sizeof...(Args)>(law, {arrays...});
    };
}

}  // namespace

NB_MODULE(_core, m) {
    m.doc() = "drill_env's compiled physics core (C++17, nanobind).";

    namespace br = drill_core::bit_rock;
    nb::module_ b = m.def_submodule("bit_rock", "The paper law's bit-rock force laws, vectorised (float64 arrays).");
    b.attr("WOB_LAW_MEAN_W0") = br::kWobLawMeanW0;
    b.attr("WOB_LAW_AS_PRINTED") = br::kWobLawAsPrinted;
    b.def("friction_profile", vectorised(&br::friction_profile), "speed_rad_s"_a, "alpha1"_a, "alpha2"_a,
          "xi(w) = tanh(w) + alpha1 w / (1 + alpha2 w^2) (dimensionless), w in rad/s.");
    b.def("friction_profile_slope", vectorised(&br::friction_profile_slope), "speed_rad_s"_a, "alpha1"_a,
          "alpha2"_a, "d xi / d w (s/rad); negative where the friction weakens with speed.");
    b.def("eq18_law", vectorised(&br::eq18_law), "bit_angle_rad"_a, "mean_wob_n"_a, "formation_stiffness_n_m"_a,
          "depth_of_cut_m"_a, "Eq. 18 as printed, W0 + k_f x0 (1 - sin phi_bit) (N).");
    b.def("shifted_wob_law", vectorised(&br::shifted_wob_law), "eq18_wob_n"_a, "shift_n"_a,
          "eq18_wob - shift, clipped at 0 (N; NaN stays NaN).");
    b.def("wob_law", vectorised(&br::wob_law), "bit_angle_rad"_a, "mean_wob_n"_a, "formation_stiffness_n_m"_a,
          "depth_of_cut_m"_a, "law_code"_a,
          "WOB (N): max(W0 - k_f x0 sin phi_bit, 0) (law_code 0) or W0 + k_f x0 (1 - sin phi_bit) (law_code 1).");
    b.def("tob_law", vectorised(&br::tob_law), "wob_n"_a, "bit_speed_rad_s"_a, "friction_coefficient"_a,
          "friction_radius_m"_a, "alpha1"_a, "alpha2"_a, "TOB (N m) = mu_k * WOB * R * xi(bit speed).");
    b.def("rop_law", vectorised(&br::rop_law), "wob_n"_a, "bit_speed_rad_s"_a, "depth_of_cut_m"_a,
          "reference_wob_n"_a, "ROP (m/s) = x0 WOB / W_ref * max(bit speed, 0) / (2 pi); 0 when W_ref = 0.");
}
