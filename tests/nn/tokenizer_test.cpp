#include <gtest/gtest.h>

#include "engine/nn/tokenizer.hpp"
