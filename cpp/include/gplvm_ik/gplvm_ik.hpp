#pragma once
// Everything a C++ host needs: #include <gplvm_ik/gplvm_ik.hpp>.
#include "gplvm_ik/blas.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/ik.hpp"
#include "gplvm_ik/io.hpp"
#include "gplvm_ik/kernel.hpp"
#include "gplvm_ik/scaled_gplvm.hpp"
#include "gplvm_ik/skeleton.hpp"
#include "gplvm_ik/sparse.hpp"
#include "gplvm_ik/topology.hpp"
#include "gplvm_ik/training.hpp"
#include "gplvm_ik/types.hpp"
#include "gplvm_ik/version.hpp"
