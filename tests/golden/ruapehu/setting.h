/*
 * setting.h -- every layer's parameters
 * Written by RTC Terrain <version> from the scene "Mount Ruapehu (test)".
 * RenderMan Shading Language 1 for Aqsis 1.8: compile with  aqsl -I. terrain_shader.sl
 * Generated: re-export instead of editing; every number is the float32 value of the
 * scene's compiled plan, written so that it reads back bit-exactly.
 */
#ifndef RTC_SETTING_H
#define RTC_SETTING_H 1

/* Units: metres (heights, bump size, noise offsets), degrees (slopes), cycles per metre
 * (noise frequency); colours are scene-linear RGB (converted from the scene's sRGB).
 * Heights are metres above the terrain's lowest sample; ratio limits are already
 * converted with the terrain's height range of 39 m.
 * A turbulence is T(P; FREQ, AMP, OCTAVES, PERSISTENCE, OFFSET) of turbulence.h;
 * bump FREQ and AMP already include mimic and bumpiness. A limit with LOWER/UPPER is a
 * smooth band (crossover); one with EDGE is a hard step (zero-width crossover). */

/* Layer 0 "Base" (identifier Base): the base surface: covers everywhere */
#define L0_KA 1
#define L0_KD 1
#define L0_C1 color (0.052860647, 0.030713445, 0.022173885)
#define L0_C2 color (0.020288562, 0.035601314, 0.017641954)
#define L0_C3 color (0.064803265, 0.054480277, 0.0129830325)
#define L0_C4 color (0.019382361, 0.012286488, 0.010329823)
#define L0_COLOUR_FREQ 0.09
#define L0_COLOUR_AMP 0.7
#define L0_COLOUR_OCTAVES 5
#define L0_COLOUR_PERSISTENCE 0.5
#define L0_COLOUR_OFFSET1 vector (111.06765, -314.1762, -458.69394)
#define L0_COLOUR_OFFSET2 vector (319.39966, 107.84484, -65.823494)
#define L0_COLOUR_OFFSET3 vector (462.72604, 277.434, 323.27606)
#define L0_BUMP_SIZE 0.25
#define L0_BUMP_FREQ 0.4
#define L0_BUMP_AMP 0.7
#define L0_BUMP_OCTAVES 7
#define L0_BUMP_PERSISTENCE 0.5
#define L0_BUMP_OFFSET vector (-67.22797, 244.71655, 112.3652)

/* Layer 1 "Rock" (identifier Rock): child of layer 0 "Base" */
#define L1_KA 1
#define L1_KD 1
#define L1_C1 color (0.2158605, 0.2158605, 0.2158605)
#define L1_C2 color (0.5271151, 0.5271151, 0.5271151)
#define L1_C3 color (0.051269457, 0, 0)
#define L1_C4 color (0.2158605, 0.2158605, 0.051269457)
#define L1_COLOUR_FREQ 0.15
#define L1_COLOUR_AMP 0.7
#define L1_COLOUR_OCTAVES 4
#define L1_COLOUR_PERSISTENCE 0.5
#define L1_COLOUR_OFFSET1 vector (455.91763, -257.74304, 152.63335)
#define L1_COLOUR_OFFSET2 vector (238.65999, -350.14462, 484.1011)
#define L1_COLOUR_OFFSET3 vector (-52.821835, 95.131454, -130.21808)
#define L1_BUMP_SIZE 0.25
#define L1_BUMP_FREQ 0.8
#define L1_BUMP_AMP 0.7
#define L1_BUMP_OCTAVES 4
#define L1_BUMP_PERSISTENCE 0.5
#define L1_BUMP_OFFSET vector (-429.1115, 282.18704, -117.785065)
#define L1_MIN_HEIGHT_LOWER 13.38
#define L1_MIN_HEIGHT_UPPER 39.16
#define L1_MIN_SLOPE_LOWER 1
#define L1_MIN_SLOPE_UPPER 4
#define L1_MAX_SLOPE_LOWER 2
#define L1_MAX_SLOPE_UPPER 5
#define L1_CROSS_FREQ 0.8
#define L1_CROSS_AMP 0.7
#define L1_CROSS_OCTAVES 4
#define L1_CROSS_PERSISTENCE 0.5
#define L1_CROSS_OFFSET vector (-291.3624, 68.73496, 307.11853)

/* Layer 2 "Snow" (identifier Snow): child of layer 0 "Base" */
#define L2_KA 1
#define L2_KD 1
#define L2_C1 color (1, 1, 1)
#define L2_C2 color (0.9734453, 0.9734453, 0.9734453)
#define L2_C3 color (0.9734453, 0.9734453, 0.9734453)
#define L2_C4 color (0.9386857, 0.9386857, 0.9386857)
#define L2_COLOUR_FREQ 0.2
#define L2_COLOUR_AMP 0.7
#define L2_COLOUR_OCTAVES 4
#define L2_COLOUR_PERSISTENCE 0.5
#define L2_COLOUR_OFFSET1 vector (197.37189, -413.28455, -297.10217)
#define L2_COLOUR_OFFSET2 vector (76.564445, 479.34418, -293.95874)
#define L2_COLOUR_OFFSET3 vector (176.44208, 95.98635, 475.57364)
#define L2_BUMP_SIZE 0.25
#define L2_BUMP_FREQ 0.2
#define L2_BUMP_AMP 0.7
#define L2_BUMP_OCTAVES 4
#define L2_BUMP_PERSISTENCE 0.5
#define L2_BUMP_OFFSET vector (-58.94809, 278.58636, 375.67728)
#define L2_MIN_HEIGHT_LOWER 17.85
#define L2_MIN_HEIGHT_UPPER 53.55
#define L2_MAX_SLOPE_LOWER 40
#define L2_MAX_SLOPE_UPPER 50
#define L2_CROSS_FREQ 0.8
#define L2_CROSS_AMP 0.7
#define L2_CROSS_OCTAVES 4
#define L2_CROSS_PERSISTENCE 0.5
#define L2_CROSS_OFFSET vector (-88.027916, 42.01001, -252.03224)

#endif /* RTC_SETTING_H */
