/*
 * resolve_function.h -- where each layer shows: height/slope limits, crossovers
 * Written by RTC Terrain <version> from the scene "Mount Ruapehu (test)".
 * RenderMan Shading Language 1 for Aqsis 1.8: compile with  aqsl -I. terrain_shader.sl
 * Generated: re-export instead of editing; every number is the float32 value of the
 * scene's compiled plan, written so that it reads back bit-exactly.
 */
#ifndef RTC_RESOLVE_FUNCTION_H
#define RTC_RESOLVE_FUNCTION_H 1

#include "setting.h"
#include "turbulence.h"

/* The crossovers filtered over a micropolygon, the argument taken as linear across it
 * (fu, fv: its change over one micropolygon in u and v). Each returns the filter centred
 * on the vertex (for Ci, which Aqsis interpolates between vertices) and puts into
 * share the one over the micropolygon the vertex starts (an AOV's value). Both are
 * step(edge, x) and smoothstep(lower, upper, x) where the micropolygon has no size. */
float rtc_smooth_integral(float q)
{
    float c = clamp(q, 0, 1);
    return c * c * c - 0.5 * c * c * c * c + max(q - 1, 0);
}

/* smoothstep(0, 1, ramp) averaged over a box w wide around ramp (w >= 1e-3). */
float rtc_smooth_box(float ramp; float w)
{
    float rc = clamp(ramp, -0.5 * w, 1 + 0.5 * w);
    float g_hi = rtc_smooth_integral(rc + 0.5 * w);
    float g_lo = rtc_smooth_integral(rc - 0.5 * w);
    return clamp((g_hi - g_lo) / w, 0, 1);
}

/* smoothstep(lower, upper, x) over the micropolygon. */
float rtc_smooth_cover(float lower; float upper; float x; output float share)
{
    float ramp = (x - lower) / (upper - lower);
    float ru = Du(ramp) * du / max(Du(u), 1e-12);
    float rv = Dv(ramp) * dv / max(Dv(v), 1e-12);
    float wr = sqrt(ru * ru + rv * rv);
    float w = max(wr, 1e-3);
    float sized = step(1e-3, wr);
    share = mix(smoothstep(0, 1, ramp), rtc_smooth_box(ramp + 0.5 * (ru + rv), w), sized);
    return mix(smoothstep(0, 1, ramp), rtc_smooth_box(ramp, w), sized);
}

/* Slope in degrees (Deviation 1): degrees(acos(clamp(|n_up|, 0, 1))) of the unbumped
 * normal in "shader" space (the terrain's object space, z up). */
float rtc_slope_degrees(normal Nsh)
{
    normal n = normalize(Nsh);
    return degrees(acos(clamp(abs(zcomp(n)), 0, 1)));
}

/* Layer 1 "Rock": its own mask M_L (spec 4.3),
 * the product of its limits; a band lies inside the allowed range. height: metres
 * above the lowest sample; slope: degrees. The crossover noise rn is added in each limit's own unit (Deviation 2). */
float rtc_mask_Rock(point Psh; float height, slope; output float share)
{
    float rn = rtc_turbulence(Psh, L1_CROSS_FREQ, L1_CROSS_AMP, L1_CROSS_OCTAVES, L1_CROSS_PERSISTENCE, L1_CROSS_OFFSET);
    float mc_min_height;
    float m_min_height = rtc_smooth_cover(L1_MIN_HEIGHT_LOWER + rn, L1_MIN_HEIGHT_UPPER + rn, height, mc_min_height);
    float mc_min_slope;
    float m_min_slope = rtc_smooth_cover(L1_MIN_SLOPE_LOWER + rn, L1_MIN_SLOPE_UPPER + rn, slope, mc_min_slope);
    float mc_max_slope;
    float m_max_slope = 1 - rtc_smooth_cover(L1_MAX_SLOPE_LOWER + rn, L1_MAX_SLOPE_UPPER + rn, slope, mc_max_slope);
    mc_max_slope = 1 - mc_max_slope;
    share = mc_min_height * mc_min_slope * mc_max_slope;
    return m_min_height * m_min_slope * m_max_slope;
}

/* Layer 2 "Snow": its own mask M_L (spec 4.3),
 * the product of its limits; a band lies inside the allowed range. height: metres
 * above the lowest sample; slope: degrees. The crossover noise rn is added in each limit's own unit (Deviation 2). */
float rtc_mask_Snow(point Psh; float height, slope; output float share)
{
    float rn = rtc_turbulence(Psh, L2_CROSS_FREQ, L2_CROSS_AMP, L2_CROSS_OCTAVES, L2_CROSS_PERSISTENCE, L2_CROSS_OFFSET);
    float mc_min_height;
    float m_min_height = rtc_smooth_cover(L2_MIN_HEIGHT_LOWER + rn, L2_MIN_HEIGHT_UPPER + rn, height, mc_min_height);
    float mc_max_slope;
    float m_max_slope = 1 - rtc_smooth_cover(L2_MAX_SLOPE_LOWER + rn, L2_MAX_SLOPE_UPPER + rn, slope, mc_max_slope);
    mc_max_slope = 1 - mc_max_slope;
    share = mc_min_height * mc_max_slope;
    return m_min_height * m_max_slope;
}

#endif /* RTC_RESOLVE_FUNCTION_H */
