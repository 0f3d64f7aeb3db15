// The GEMM backend (oneDNN): y = x W^T + b with weights packed once.
#pragma once
