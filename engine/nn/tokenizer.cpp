#include "engine/nn/tokenizer.hpp"
