/*
 * turbulence.h -- the turbulence T of spec 3.1
 * Written by RTC Terrain <version> from the scene "Mount Ruapehu (test)".
 * RenderMan Shading Language 1 for Aqsis 1.8: compile with  aqsl -I. terrain_shader.sl
 * Generated: re-export instead of editing; every number is the float32 value of the
 * scene's compiled plan, written so that it reads back bit-exactly.
 */
#ifndef RTC_TURBULENCE_H
#define RTC_TURBULENCE_H 1

/* T(P; f, a, n, p, o) = sum over i < n of a_i * |2 noise((P + o) f_i) - 1|
 * with f_0 = f, a_0 = a, f_{i+1} = f_i / p, a_{i+1} = a_i p (spec 3.1), computed in
 * float32 exactly as the plan's octave table. Aqsis's noise() returns [0, 1]; it is not
 * Cycles' Perlin noise, so patterns differ from the Blender render (statistics agree).
 * Pt is in "shader" space: the terrain's object space in metres. */
float rtc_turbulence(point Pt; float freq, amp, octaves, persistence; vector offset)
{
    point q = Pt + offset;
    float f = freq;
    float a = amp;
    float total = 0;
    float i;
    float nv;
    for (i = 0; i < octaves; i += 1) {
        nv = noise(q * f);
        total += a * abs(2 * nv - 1);
        f = f / persistence;
        a = a * persistence;
    }
    return total;
}

#endif /* RTC_TURBULENCE_H */
