#pragma once
// Thin wrappers over the Fortran LAPACK/BLAS routines the hot paths use
// (linked from OpenBLAS or any reference-compatible LAPACK). Matrices are
// column-major Eigen::MatrixXd; only the lower triangle is read or written.
#include <cstddef>

#include "gplvm_ik/types.hpp"

extern "C" {
void dpotrf_(const char* uplo, const int* n, double* a, const int* lda, int* info, std::size_t);
void dpotri_(const char* uplo, const int* n, double* a, const int* lda, int* info, std::size_t);
void dpotrs_(const char* uplo, const int* n, const int* nrhs, const double* a, const int* lda, double* b,
             const int* ldb, int* info, std::size_t);
void dsyrk_(const char* uplo, const char* trans, const int* n, const int* k, const double* alpha,
            const double* a, const int* lda, const double* beta, double* c, const int* ldc, std::size_t,
            std::size_t);
void dsymm_(const char* side, const char* uplo, const int* m, const int* n, const double* alpha, const double* a,
            const int* lda, const double* b, const int* ldb, const double* beta, double* c, const int* ldc,
            std::size_t, std::size_t);
void dgemm_(const char* ta, const char* tb, const int* m, const int* n, const int* k, const double* alpha,
            const double* a, const int* lda, const double* b, const int* ldb, const double* beta, double* c,
            const int* ldc, std::size_t, std::size_t);
void dtrtri_(const char* uplo, const char* diag, const int* n, double* a, const int* lda, int* info, std::size_t,
             std::size_t);
void dtrmm_(const char* side, const char* uplo, const char* transa, const char* diag, const int* m, const int* n,
            const double* alpha, const double* a, const int* lda, double* b, const int* ldb, std::size_t,
            std::size_t, std::size_t, std::size_t);
void dtrsm_(const char* side, const char* uplo, const char* transa, const char* diag, const int* m, const int* n,
            const double* alpha, const double* a, const int* lda, double* b, const int* ldb, std::size_t,
            std::size_t, std::size_t, std::size_t);
}

namespace gplvm_ik::detail {

// In-place lower Cholesky factor of the n x n leading block of a.
// Returns LAPACK's info: 0 on success, k > 0 if the leading minor k is not
// positive definite.
inline int potrf_lower(Matrix& a) {
  const int n = static_cast<int>(a.rows()), lda = static_cast<int>(a.outerStride());
  int info = 0;
  dpotrf_("L", &n, a.data(), &lda, &info, 1);
  return info;
}

// Lower triangle of K^-1 from the lower factor stored in a.
inline int potri_lower(Matrix& a) {
  const int n = static_cast<int>(a.rows()), lda = static_cast<int>(a.outerStride());
  int info = 0;
  dpotri_("L", &n, a.data(), &lda, &info, 1);
  return info;
}

// b <- K^-1 b with K = L L^T, L the lower factor in l.
inline void potrs_lower(const Matrix& l, Matrix& b) {
  const int n = static_cast<int>(l.rows()), nrhs = static_cast<int>(b.cols());
  const int lda = static_cast<int>(l.outerStride()), ldb = static_cast<int>(b.outerStride());
  int info = 0;
  dpotrs_("L", &n, &nrhs, l.data(), &lda, b.data(), &ldb, &info, 1);
}

// Lower triangle of c <- alpha a a^T + beta c, a[n, k].
inline void syrk_lower(double alpha, const Matrix& a, double beta, Matrix& c) {
  const int n = static_cast<int>(a.rows()), k = static_cast<int>(a.cols());
  const int lda = static_cast<int>(a.outerStride()), ldc = static_cast<int>(c.outerStride());
  dsyrk_("L", "N", &n, &k, &alpha, a.data(), &lda, &beta, c.data(), &ldc, 1, 1);
}

// c <- S b for the symmetric S stored in the lower triangle of s.
inline void symm_lower(const Matrix& s, const Matrix& b, Matrix& c) {
  const int m = static_cast<int>(b.rows()), n = static_cast<int>(b.cols());
  const int lds = static_cast<int>(s.outerStride()), ldb = static_cast<int>(b.outerStride());
  const int ldc = static_cast<int>(c.outerStride());
  const double one = 1.0, zero = 0.0;
  dsymm_("L", "L", &m, &n, &one, s.data(), &lds, b.data(), &ldb, &zero, c.data(), &ldc, 1, 1);
}

// c <- alpha op(a) op(b) + beta c, op = transpose when t is 'T'.
inline void gemm(char ta, char tb, double alpha, const Matrix& a, const Matrix& b, double beta, Matrix& c) {
  const int m = static_cast<int>(c.rows()), n = static_cast<int>(c.cols());
  const int k = static_cast<int>(ta == 'T' ? a.rows() : a.cols());
  const int lda = static_cast<int>(a.outerStride()), ldb = static_cast<int>(b.outerStride());
  const int ldc = static_cast<int>(c.outerStride());
  dgemm_(&ta, &tb, &m, &n, &k, &alpha, a.data(), &lda, b.data(), &ldb, &beta, c.data(), &ldc, 1, 1);
}

// b <- L^-1 b (trans 'N') or L^-T b (trans 'T'), L the lower triangle of l.
inline void trsm_lower(char trans, const Matrix& l, Matrix& b) {
  const int m = static_cast<int>(b.rows()), n = static_cast<int>(b.cols());
  const int lda = static_cast<int>(l.outerStride()), ldb = static_cast<int>(b.outerStride());
  const double one = 1.0;
  dtrsm_("L", "L", &trans, "N", &m, &n, &one, l.data(), &lda, b.data(), &ldb, 1, 1, 1, 1);
}

// In-place inverse of the lower triangle of a (the upper part is left alone).
inline int trtri_lower(Matrix& a) {
  const int n = static_cast<int>(a.rows()), lda = static_cast<int>(a.outerStride());
  int info = 0;
  dtrtri_("L", "N", &n, a.data(), &lda, &info, 1, 1);
  return info;
}

// b <- L b (trans 'N') or L^T b (trans 'T'), L the lower triangle of l.
// (OpenBLAS's trmm runs at gemm speed; its trsm on wide right-hand sides is
// several times slower, so a solve with a small L is its inverse's trmm.)
inline void trmm_lower(const Matrix& l, Matrix& b, char trans = 'N') {
  const int m = static_cast<int>(b.rows()), n = static_cast<int>(b.cols());
  const int lda = static_cast<int>(l.outerStride()), ldb = static_cast<int>(b.outerStride());
  const double one = 1.0;
  dtrmm_("L", "L", &trans, "N", &m, &n, &one, l.data(), &lda, b.data(), &ldb, 1, 1, 1, 1);
}

}  // namespace gplvm_ik::detail
