#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#extension GL_EXT_shader_16bit_storage : require
// sparse_conv.comp with float16 storage of weights and activations and float32 arithmetic (the
// --precision fp16 path), for devices with storageBuffer16BitAccess. Each output's sum runs in the same
// order as in sparse_conv.comp; only the loads and the final store round.
#define HALF_STORAGE 1
#include "sparse_conv_body.glsl"
