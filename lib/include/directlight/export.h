#pragma once
// DL_API marks libdirectlight's public API. The library is built with hidden visibility, so that
// only what carries it is exported: its own internals and the template code of its dependencies
// stay private (fewer symbols to resolve at start-up, and no clash with a renderer's own copies).

#if defined(__GNUC__) || defined(__clang__)
#define DL_API __attribute__((visibility("default")))
#else
#define DL_API
#endif
