#pragma once
// The one export macro. Both libraries are built with every symbol hidden (-fvisibility=hidden); what a
// public header marks FLOW4D_API is the whole of their exported interface (nm -D --defined-only shows it).
#define FLOW4D_API __attribute__((visibility("default")))
