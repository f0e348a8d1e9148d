/*
 * colour.h -- each layer's colour from its four colours, and lighting
 * Written by RTC Terrain <version> from the scene "Mount Ruapehu (test)".
 * RenderMan Shading Language 1 for Aqsis 1.8: compile with  aqsl -I. terrain_shader.sl
 * Generated: re-export instead of editing; every number is the float32 value of the
 * scene's compiled plan, written so that it reads back bit-exactly.
 */
#ifndef RTC_COLOUR_H
#define RTC_COLOUR_H 1

#include "setting.h"
#include "turbulence.h"

/* Lit colour of one layer (spec 4.1): Ct (Ka ambient() + Kd diffuse(Nf)); the shader
 * multiplies by Oi once, after the layers are mixed (as Cycles mixes closures). */
color rtc_lit(color Ct; normal Nf; float Ka, Kd)
{
    return Ct * (Ka * ambient() + Kd * diffuse(Nf));
}

/* Layer 0 "Base": four-colour mix (spec 4.1):
 * Ct = mix(mix(c1, c2, ss(t1)), mix(c3, c4, ss(t2)), ss(t3)), ss = smoothstep(0, 1, .)
 * (a mix between two equal colours is left out). */
color rtc_colour_Base(point Psh; color c1; color c2; color c3; color c4)
{
    float t1 = rtc_turbulence(Psh, L0_COLOUR_FREQ, L0_COLOUR_AMP, L0_COLOUR_OCTAVES, L0_COLOUR_PERSISTENCE, L0_COLOUR_OFFSET1);
    float t2 = rtc_turbulence(Psh, L0_COLOUR_FREQ, L0_COLOUR_AMP, L0_COLOUR_OCTAVES, L0_COLOUR_PERSISTENCE, L0_COLOUR_OFFSET2);
    float t3 = rtc_turbulence(Psh, L0_COLOUR_FREQ, L0_COLOUR_AMP, L0_COLOUR_OCTAVES, L0_COLOUR_PERSISTENCE, L0_COLOUR_OFFSET3);
    color c12 = mix(c1, c2, smoothstep(0, 1, t1));
    color c34 = mix(c3, c4, smoothstep(0, 1, t2));
    return mix(c12, c34, smoothstep(0, 1, t3));
}

/* Layer 1 "Rock": four-colour mix (spec 4.1):
 * Ct = mix(mix(c1, c2, ss(t1)), mix(c3, c4, ss(t2)), ss(t3)), ss = smoothstep(0, 1, .)
 * (a mix between two equal colours is left out). */
color rtc_colour_Rock(point Psh; color c1; color c2; color c3; color c4)
{
    float t1 = rtc_turbulence(Psh, L1_COLOUR_FREQ, L1_COLOUR_AMP, L1_COLOUR_OCTAVES, L1_COLOUR_PERSISTENCE, L1_COLOUR_OFFSET1);
    float t2 = rtc_turbulence(Psh, L1_COLOUR_FREQ, L1_COLOUR_AMP, L1_COLOUR_OCTAVES, L1_COLOUR_PERSISTENCE, L1_COLOUR_OFFSET2);
    float t3 = rtc_turbulence(Psh, L1_COLOUR_FREQ, L1_COLOUR_AMP, L1_COLOUR_OCTAVES, L1_COLOUR_PERSISTENCE, L1_COLOUR_OFFSET3);
    color c12 = mix(c1, c2, smoothstep(0, 1, t1));
    color c34 = mix(c3, c4, smoothstep(0, 1, t2));
    return mix(c12, c34, smoothstep(0, 1, t3));
}

/* Layer 2 "Snow": four-colour mix (spec 4.1):
 * Ct = mix(mix(c1, c2, ss(t1)), mix(c3, c4, ss(t2)), ss(t3)), ss = smoothstep(0, 1, .)
 * (a mix between two equal colours is left out). */
color rtc_colour_Snow(point Psh; color c1; color c2; color c3; color c4)
{
    float t1 = rtc_turbulence(Psh, L2_COLOUR_FREQ, L2_COLOUR_AMP, L2_COLOUR_OCTAVES, L2_COLOUR_PERSISTENCE, L2_COLOUR_OFFSET1);
    float t2 = rtc_turbulence(Psh, L2_COLOUR_FREQ, L2_COLOUR_AMP, L2_COLOUR_OCTAVES, L2_COLOUR_PERSISTENCE, L2_COLOUR_OFFSET2);
    float t3 = rtc_turbulence(Psh, L2_COLOUR_FREQ, L2_COLOUR_AMP, L2_COLOUR_OCTAVES, L2_COLOUR_PERSISTENCE, L2_COLOUR_OFFSET3);
    color c12 = mix(c1, c2, smoothstep(0, 1, t1));
    color c34 = mix(c3, c4, smoothstep(0, 1, t2));
    return mix(c12, c34, smoothstep(0, 1, t3));
}

#endif /* RTC_COLOUR_H */
