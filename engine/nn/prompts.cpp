#include "engine/nn/prompts.hpp"
