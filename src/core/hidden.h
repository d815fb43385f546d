#pragma once
// A public class's implementation struct (Engine::Impl, Model::Data, ...) is nested in a class the public
// header exports (FLOW4D_API, flow4d/export.h), so it would be exported with it; its definition says not.
#define FLOW4D_HIDDEN __attribute__((visibility("hidden")))
