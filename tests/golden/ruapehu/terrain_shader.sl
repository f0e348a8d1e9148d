/*
 * terrain_shader.sl -- the terrain's surface shader
 * Written by RTC Terrain <version> from the scene "Mount Ruapehu (test)".
 * RenderMan Shading Language 1 for Aqsis 1.8: compile with  aqsl -I. terrain_shader.sl
 * Generated: re-export instead of editing; every number is the float32 value of the
 * scene's compiled plan, written so that it reads back bit-exactly.
 */
#include "setting.h"
#include "turbulence.h"
#include "colour.h"
#include "bump_mapping.h"
#include "resolve_function.h"

/* The terrain's surface (spec 4): per layer in pre-order its colour, normal and lit
 * colour; result = mix(result, lit_L, M_eff) with M_eff = M_L times its ancestors'
 * masks (spec 4.4). Parameters: each layer's Ka, Kd and the colours it mixes, with
 * the setting.h values as defaults (the RIB passes the same values). */
color rtc_centre_colour(color x)
{
    float ku = du / max(Du(u), 1e-12);
    float kv = dv / max(Dv(v), 1e-12);
    color xv = Dv(x) * kv;
    color y = x + 0.5 * (Du(x) * ku + xv) + 0.25 * Du(xv) * ku;
    return color(max(comp(y, 0), 0), max(comp(y, 1), 0), max(comp(y, 2), 0));
}

surface terrain_shader(
    float Ka_Base = L0_KA;
    float Kd_Base = L0_KD;
    color c1_Base = L0_C1;
    color c2_Base = L0_C2;
    color c3_Base = L0_C3;
    color c4_Base = L0_C4;
    float Ka_Rock = L1_KA;
    float Kd_Rock = L1_KD;
    color c1_Rock = L1_C1;
    color c2_Rock = L1_C2;
    color c3_Rock = L1_C3;
    color c4_Rock = L1_C4;
    float Ka_Snow = L2_KA;
    float Kd_Snow = L2_KD;
    color c1_Snow = L2_C1;
    color c2_Snow = L2_C2;
    color c3_Snow = L2_C3;
    color c4_Snow = L2_C4;
    float constant_shading = 0;
    output varying float out_eff_Base = 0;
    output varying float out_eff_Rock = 0;
    output varying float out_eff_Snow = 0;
    output varying color out_linear = 0
)
{
    point Psh = transform("shader", P);
    float height = zcomp(Psh);
    float slope = rtc_slope_degrees(ntransform("shader", N));
    normal Nup = faceforward(normalize(Ng), I);

    /* Layer 0 "Base" (the base) */
    color Ct_Base = rtc_colour_Base(Psh, c1_Base, c2_Base, c3_Base, c4_Base);
    normal Nf_Base = rtc_bump(P, Psh, Nup, L0_BUMP_SIZE, L0_BUMP_FREQ, L0_BUMP_AMP, L0_BUMP_OCTAVES, L0_BUMP_PERSISTENCE, L0_BUMP_OFFSET);
    color result = rtc_lit(Ct_Base, Nf_Base, Ka_Base, Kd_Base);
    out_eff_Base = 1;

    /* Layer 1 "Rock" (child of "Base") */
    float Mc_Rock;
    float M_Rock = rtc_mask_Rock(Psh, height, slope, Mc_Rock);
    color Ct_Rock = rtc_colour_Rock(Psh, c1_Rock, c2_Rock, c3_Rock, c4_Rock);
    normal Nf_Rock = rtc_bump(P, Psh, Nup, L1_BUMP_SIZE, L1_BUMP_FREQ, L1_BUMP_AMP, L1_BUMP_OCTAVES, L1_BUMP_PERSISTENCE, L1_BUMP_OFFSET);
    result = mix(result, rtc_lit(Ct_Rock, Nf_Rock, Ka_Rock, Kd_Rock), M_Rock);
    out_eff_Rock = Mc_Rock;  /* over the micropolygon this vertex starts */

    /* Layer 2 "Snow" (child of "Base") */
    float Mc_Snow;
    float M_Snow = rtc_mask_Snow(Psh, height, slope, Mc_Snow);
    color Ct_Snow = rtc_colour_Snow(Psh, c1_Snow, c2_Snow, c3_Snow, c4_Snow);
    normal Nf_Snow = rtc_bump(P, Psh, Nup, L2_BUMP_SIZE, L2_BUMP_FREQ, L2_BUMP_AMP, L2_BUMP_OCTAVES, L2_BUMP_PERSISTENCE, L2_BUMP_OFFSET);
    result = mix(result, rtc_lit(Ct_Snow, Nf_Snow, Ka_Snow, Kd_Snow), M_Snow);
    out_eff_Snow = Mc_Snow;  /* over the micropolygon this vertex starts */

    Oi = Os;
    Ci = Oi * result;
    /* Aqsis keeps these from a micropolygon's first vertex: moved to its centre */
    if (constant_shading != 0) {
        Ci = rtc_centre_colour(Ci);
    }
    out_linear = rtc_centre_colour(result);
}
