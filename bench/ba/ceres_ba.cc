// Ceres Solver side of the markerless BA benchmark: reads a BAL file, builds the standard
// BAL problem (camera block of 9, point block of 3, autodiff reprojection error as in Ceres's
// own bundle_adjuster), solves with the requested linear solver, loss, iteration budget and
// threads, and prints one JSON line.
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace {

struct BalReprojection {
  BalReprojection(double x, double y) : x_(x), y_(y) {}
  template <typename T>
  bool operator()(const T* cam, const T* point, T* residual) const {
    T p[3];
    ceres::AngleAxisRotatePoint(cam, point, p);
    p[0] += cam[3];
    p[1] += cam[4];
    p[2] += cam[5];
    const T xp = -p[0] / p[2];
    const T yp = -p[1] / p[2];
    const T r2 = xp * xp + yp * yp;
    const T d = T(1.0) + r2 * (cam[7] + cam[8] * r2);
    residual[0] = cam[6] * d * xp - T(x_);
    residual[1] = cam[6] * d * yp - T(y_);
    return true;
  }
  double x_, y_;
};

bool ReadBal(const char* path, int* nc, int* np, std::vector<int>* cam_idx, std::vector<int>* pt_idx,
             std::vector<double>* obs, std::vector<double>* params) {
  std::ifstream in(path);
  int no = 0;
  if (!(in >> *nc >> *np >> no)) return false;
  cam_idx->resize(no);
  pt_idx->resize(no);
  obs->resize(2 * no);
  for (int i = 0; i < no; ++i) {
    if (!(in >> (*cam_idx)[i] >> (*pt_idx)[i] >> (*obs)[2 * i] >> (*obs)[2 * i + 1])) return false;
  }
  params->resize(9 * *nc + 3 * *np);
  for (double& v : *params) {
    if (!(in >> v)) return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 6) {
    std::fprintf(stderr, "usage: ceres_ba FILE none|huber|cauchy sparse_schur|iterative_schur MAX_ITERATIONS THREADS\n");
    return 2;
  }
  const char* path = argv[1];
  const std::string loss = argv[2];
  const std::string solver = argv[3];
  const int max_iterations = std::atoi(argv[4]);
  const int threads = std::atoi(argv[5]);
  int nc = 0, np = 0;
  std::vector<int> cam_idx, pt_idx;
  std::vector<double> obs, params;
  if (!ReadBal(path, &nc, &np, &cam_idx, &pt_idx, &obs, &params)) {
    std::fprintf(stderr, "%s: not a readable BAL file\n", path);
    return 1;
  }
  const auto start = std::chrono::steady_clock::now();
  ceres::Problem problem;
  double* cams = params.data();
  double* points = params.data() + 9 * nc;
  for (size_t i = 0; i < cam_idx.size(); ++i) {
    ceres::LossFunction* lf = nullptr;
    if (loss == "huber") lf = new ceres::HuberLoss(1.0);
    if (loss == "cauchy") lf = new ceres::CauchyLoss(1.0);
    auto* cost = new ceres::AutoDiffCostFunction<BalReprojection, 2, 9, 3>(new BalReprojection(obs[2 * i], obs[2 * i + 1]));
    problem.AddResidualBlock(cost, lf, cams + 9 * cam_idx[i], points + 3 * pt_idx[i]);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = solver == "iterative_schur" ? ceres::ITERATIVE_SCHUR : ceres::SPARSE_SCHUR;
  options.preconditioner_type = ceres::SCHUR_JACOBI;
  options.max_num_iterations = max_iterations;
  options.num_threads = threads;
  options.minimizer_progress_to_stdout = false;
  options.logging_type = ceres::SILENT;
  auto* ordering = new ceres::ParameterBlockOrdering;
  for (int j = 0; j < np; ++j) ordering->AddElementToGroup(points + 3 * j, 0);
  for (int i = 0; i < nc; ++i) ordering->AddElementToGroup(cams + 9 * i, 1);
  options.linear_solver_ordering.reset(ordering);
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf(
      "{\"solver\": \"ceres_%s\", \"file\": \"%s\", \"loss\": \"%s\", \"initial_cost\": %.10g, \"final_cost\": %.10g, "
      "\"iterations\": %d, \"successful_steps\": %d, \"termination\": \"%s\", \"wall_s\": %.6f, \"solver_s\": %.6f, "
      "\"threads\": %d}\n",
      solver.c_str(), path, loss.c_str(), summary.initial_cost, summary.final_cost,
      summary.num_successful_steps + summary.num_unsuccessful_steps, summary.num_successful_steps,
      ceres::TerminationTypeToString(summary.termination_type), wall, summary.total_time_in_seconds,
      summary.num_threads_used);
  return 0;
}
