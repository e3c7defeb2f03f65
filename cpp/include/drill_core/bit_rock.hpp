// Bit-rock interaction of the paper law (Khulief et al. 2007, eqs. 18-21), SI units.
//
// The scalar force laws of drill_env/bit_rock.py, one function each, written with the same
// operations in the same order as the Python bodies there (Python evaluates a * b * c as
// (a * b) * c, and so does C++), so that, compiled without fast-math and without
// floating-point contraction (no fused multiply-add: CMakeLists.txt sets the flags), each
// returns bit for bit what the Numba ufunc of the same name returns.  The transcendental
// functions are the C library's (std::tanh, std::sin, std::cosh), as Numba's are.
//
// Units: angles in rad, speeds in rad/s, forces in N, torques in N m, lengths in m.
#pragma once

#include <cmath>

namespace drill_core::bit_rock {

// The float codes of BitRockConfig.wob_law (drill_env.bit_rock.WOB_LAW_MEAN_W0 / _AS_PRINTED).
inline constexpr double kWobLawMeanW0 = 0.0;
inline constexpr double kWobLawAsPrinted = 1.0;

inline constexpr double kTwoPi = 2.0 * 3.141592653589793;  // 2.0 * math.pi, exactly

// xi(w) = tanh(w) + alpha1 w / (1 + alpha2 w^2) (dimensionless), w in rad/s.
inline double friction_profile(double speed_rad_s, double alpha1, double alpha2) {
    return std::tanh(speed_rad_s) + alpha1 * speed_rad_s / (1.0 + alpha2 * speed_rad_s * speed_rad_s);
}

// d xi / d w (s/rad); negative where the friction weakens with speed.
inline double friction_profile_slope(double speed_rad_s, double alpha1, double alpha2) {
    const double w2 = speed_rad_s * speed_rad_s;
    const double sech = std::fabs(speed_rad_s) < 350.0 ? 1.0 / std::cosh(speed_rad_s) : 0.0;
    const double d = 1.0 + alpha2 * w2;
    return sech * sech + alpha1 * (1.0 - alpha2 * w2) / (d * d);  // Numba's d ** 2 is d * d
}

// Eq. 18 as printed, W0 + k_f x0 (1 - sin phi_bit) (N): the building block of both WOB laws.
inline double eq18_law(double bit_angle_rad, double mean_wob_n, double formation_stiffness_n_m,
                       double depth_of_cut_m) {
    return mean_wob_n + formation_stiffness_n_m * depth_of_cut_m * (1.0 - std::sin(bit_angle_rad));
}

// eq18_wob - shift, clipped at 0 (N; NaN stays NaN).
inline double shifted_wob_law(double eq18_wob_n, double shift_n) {
    const double wob = eq18_wob_n - shift_n;
    return wob < 0.0 ? 0.0 : wob;
}

// WOB (N): max(W0 - k_f x0 sin phi_bit, 0) (law_code 0, "mean-w0") or
// W0 + k_f x0 (1 - sin phi_bit) (law_code 1, "eq18-as-printed"), evaluated as eq. 18 minus
// (1 - law_code) k_f x0, clipped at 0 (NaN stays NaN).
inline double wob_law(double bit_angle_rad, double mean_wob_n, double formation_stiffness_n_m,
                      double depth_of_cut_m, double law_code) {
    double wob = mean_wob_n + formation_stiffness_n_m * depth_of_cut_m * (1.0 - std::sin(bit_angle_rad));
    wob = wob - formation_stiffness_n_m * depth_of_cut_m * (1.0 - law_code);
    return wob < 0.0 ? 0.0 : wob;
}

// TOB (N m) = mu_k * WOB * R * xi(bit speed).
inline double tob_law(double wob_n, double bit_speed_rad_s, double friction_coefficient,
                      double friction_radius_m, double alpha1, double alpha2) {
    const double xi = std::tanh(bit_speed_rad_s)
                      + alpha1 * bit_speed_rad_s / (1.0 + alpha2 * bit_speed_rad_s * bit_speed_rad_s);
    return friction_coefficient * wob_n * friction_radius_m * xi;
}

// ROP (m/s) = x0 WOB / W_ref * max(bit speed, 0) / (2 pi); 0 when W_ref = 0.
// max(w, 0.0) is Python's (and Numba's): 0.0 if 0.0 > w else w (so NaN and -0.0 pass through).
inline double rop_law(double wob_n, double bit_speed_rad_s, double depth_of_cut_m, double reference_wob_n) {
    if (reference_wob_n == 0.0) return 0.0;
    const double forward = 0.0 > bit_speed_rad_s ? 0.0 : bit_speed_rad_s;
    return depth_of_cut_m * wob_n / reference_wob_n * forward / kTwoPi;
}

}  // namespace drill_core::bit_rock
