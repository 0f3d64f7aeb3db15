#include <gtest/gtest.h>

#include "engine/nn/prompts.hpp"
