// The IK's glue to NLopt's SLSQP (see detail/ik_nlopt.hpp).
#include "detail/ik_nlopt.hpp"

#include <algorithm>
#include <new>

namespace gplvm_ik::detail {

IkStatus status_of(nlopt_result code, bool unmet, bool cut) {
  if (unmet) return IkStatus::Infeasible;
  if (code == NLOPT_MAXTIME_REACHED || (code == NLOPT_FORCED_STOP && cut)) return IkStatus::Deadline;
  if (code == NLOPT_MAXEVAL_REACHED) return IkStatus::MaxIterations;
  if (code == NLOPT_ROUNDOFF_LIMITED || code < 0) return IkStatus::Roundoff;
  return IkStatus::Converged;
}

nlopt_opt make_slsqp(unsigned n, nlopt_func f, Impl& w, const double* lower, const double* upper,
                     const IkOptions& o) {
  nlopt_opt opt = nlopt_create(NLOPT_LD_SLSQP, n);
  if (!opt) throw std::bad_alloc();
  w.opt = opt;
  nlopt_set_min_objective(opt, f, &w);
  nlopt_set_lower_bounds(opt, lower);
  nlopt_set_upper_bounds(opt, upper);
  nlopt_set_ftol_rel(opt, o.ftol_rel);
  nlopt_set_xtol_rel(opt, o.xtol_rel);
  nlopt_set_maxeval(opt, o.max_evaluations);
  if (w.has_deadline)  // NLopt's own clock as a second guard (0 would mean none)
    nlopt_set_maxtime(opt, std::max(1e-6, std::chrono::duration<double>(w.deadline - Clock::now()).count()));
  return opt;
}

nlopt_result run(nlopt_opt opt, double* z, Impl& w) {
  double fmin = 0;
  const nlopt_result code = nlopt_optimize(opt, z, &fmin);
  nlopt_destroy(opt);
  w.opt = nullptr;
  if (w.error) std::rethrow_exception(w.error);
  return code;
}

}  // namespace gplvm_ik::detail
