#pragma once
// DL_API marks libdirectlight's public API. Both libraries (libdirectlight_core and
// libdirectlight_io) are built with hidden visibility, so that only what carries it is exported:
// their own internals and the template code of their dependencies stay private (fewer symbols to
// resolve at start-up, and no clash with a renderer's own copies).
//
// One macro serves both libraries: on ELF, default visibility is the same attribute where a
// symbol is defined and where it is used. (A Windows port would need one macro per library,
// dllexport while building it and dllimport while using it.)

#if defined(__GNUC__) || defined(__clang__)
#define DL_API __attribute__((visibility("default")))
#else
#define DL_API
#endif
