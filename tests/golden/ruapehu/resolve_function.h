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
float rtc_mask_Rock(point Psh; float height, slope)
{
    float rn = rtc_turbulence(Psh, L1_CROSS_FREQ, L1_CROSS_AMP, L1_CROSS_OCTAVES, L1_CROSS_PERSISTENCE, L1_CROSS_OFFSET);
    float m_min_height = smoothstep(L1_MIN_HEIGHT_LOWER + rn, L1_MIN_HEIGHT_UPPER + rn, height);
    float m_min_slope = smoothstep(L1_MIN_SLOPE_LOWER + rn, L1_MIN_SLOPE_UPPER + rn, slope);
    float m_max_slope = 1 - smoothstep(L1_MAX_SLOPE_LOWER + rn, L1_MAX_SLOPE_UPPER + rn, slope);
    return m_min_height * m_min_slope * m_max_slope;
}

/* Layer 2 "Snow": its own mask M_L (spec 4.3),
 * the product of its limits; a band lies inside the allowed range. height: metres
 * above the lowest sample; slope: degrees. The crossover noise rn is added in each limit's own unit (Deviation 2). */
float rtc_mask_Snow(point Psh; float height, slope)
{
    float rn = rtc_turbulence(Psh, L2_CROSS_FREQ, L2_CROSS_AMP, L2_CROSS_OCTAVES, L2_CROSS_PERSISTENCE, L2_CROSS_OFFSET);
    float m_min_height = smoothstep(L2_MIN_HEIGHT_LOWER + rn, L2_MIN_HEIGHT_UPPER + rn, height);
    float m_max_slope = 1 - smoothstep(L2_MAX_SLOPE_LOWER + rn, L2_MAX_SLOPE_UPPER + rn, slope);
    return m_min_height * m_max_slope;
}

#endif /* RTC_RESOLVE_FUNCTION_H */
