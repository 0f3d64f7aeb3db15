#include "engine/nn/gemm.hpp"
