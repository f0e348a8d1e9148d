/*
 * bump_mapping.h -- perturbed normals from turbulence
 * Written by RTC Terrain <version> from the scene "Mount Ruapehu (test)".
 * RenderMan Shading Language 1 for Aqsis 1.8: compile with  aqsl -I. terrain_shader.sl
 * Generated: re-export instead of editing; every number is the float32 value of the
 * scene's compiled plan, written so that it reads back bit-exactly.
 */
#ifndef RTC_BUMP_MAPPING_H
#define RTC_BUMP_MAPPING_H 1

#include "turbulence.h"

/* Bumped normal (spec 4.2): P' = P + size * T(P) * N, Nf = calculatenormal(P'),
 * kept on the side of Nup whatever the surface's orientation. Pcur: P in "current"
 * space (the camera transform is rigid, so metres there are metres in the terrain's
 * space); Psh: P in "shader" space, where the noise is evaluated; Nup: the unit
 * geometric normal facing the viewer. */
normal rtc_bump(point Pcur, Psh; normal Nup;
                float size, freq, amp, octaves, persistence; vector offset)
{
    float tb = rtc_turbulence(Psh, freq, amp, octaves, persistence, offset);
    point Pb = Pcur + size * tb * Nup;
    normal Nb = normalize(calculatenormal(Pb));
    /* into a variable first: Aqsis 1.8.4 crashes on returning ?: of a varying normal */
    normal Nr = Nb . Nup < 0 ? -Nb : Nb;
    return Nr;
}

#endif /* RTC_BUMP_MAPPING_H */
