#pragma once
// The IK's glue to NLopt's SLSQP: one optimiser per start (its bounds and
// stopping rules), its run, and the one mapping from how SLSQP ended to a
// frame's status. Both formulations (ik_reduced.cpp, ik_joint.cpp) use it.
#include <nlopt.h>

#include "detail/ik_workspace.hpp"

namespace gplvm_ik::detail {

// A start's status from how SLSQP ended: unmet goals first, then the
// budget (cut: the frame's deadline forced the stop), the evaluation
// limit, roundoff (and NLopt's failures, whose answer still meets the
// goals), else converged.
IkStatus status_of(nlopt_result code, bool unmet, bool cut);

// NLopt's SLSQP on n variables minimising f (its data: the workspace), with
// bounds [lower, upper], o's tolerances and evaluation limit, and NLopt's
// own clock at the frame's deadline, if any. The workspace holds it until
// run().
nlopt_opt make_slsqp(unsigned n, nlopt_func f, Impl& w, const double* lower, const double* upper,
                     const IkOptions& o);

// Optimises z in place, destroys opt, and rethrows what a callback threw.
nlopt_result run(nlopt_opt opt, double* z, Impl& w);

}  // namespace gplvm_ik::detail
