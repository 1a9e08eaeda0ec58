// The one place that says how code shared by host and device is marked.
#pragma once
#if defined(__CUDACC__)
#define __hostdev__ __host__ __device__
#else
#define __hostdev__
#endif
