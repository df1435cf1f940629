"""Evaluation: Eigen-split depth metrics, the 5-frame ATE, KITTI odometry errors, yaw, trajectory files.

Every number here is meant to be comparable with the published tables of GANVO (Tables I and II)
or with the public tools, so each protocol follows the public evaluation code it comes from.
One idea per module (every public name is also importable from ``ganvo_lite.evaluation``):

- :mod:`.depth` -- Table II: Eigen crop/cap/median scaling and the seven depth metrics.
- :mod:`.trajectory` -- pose-net vectors -> snippets -> chained trajectories (and back).
- :mod:`.alignment` -- one scale, Umeyama SE(3)/Sim(3).
- :mod:`.pose` -- the 5-frame ATE (Table I, SfMLearner's protocol, divided by N), KITTI devkit
  ``odometry_errors`` (100..800 m segments), RPE, full-trajectory ATE, per-frame yaw measures, the ATE
  by component of the motion (``ate_components``).
- :mod:`.benchmark` -- ``evaluate_trajectory``: kitti-odom-eval's numbers for two trajectories or files.
- :mod:`.io` -- KITTI (12/13 columns) and TUM trajectory files.
- :mod:`.smoothness` -- texture a prediction adds where the true surface is flat (the road's Laplacian).
- :mod:`.baselines` -- what a model must beat. :mod:`.tables` -- printed tables, published rows.
- :mod:`.arrays` -- input conversion with named errors; the rigid inverse (``geometry.invert_pose``).
- :mod:`.runner` -- ``evaluate_checkpoint``: a checkpoint's Table II / Table I numbers, tables and files
  (what ``python -m ganvo_lite evaluate`` runs), in documented pieces.

All functions take numpy arrays or torch tensors and return numpy arrays / Python floats.
Poses are 4x4 camera-to-world matrices (``T_w_cam``: they map camera points into the world), the
convention of the KITTI odometry ``poses/<NN>.txt`` files.
"""
from __future__ import annotations

from .alignment import ALIGNMENTS, align_trajectory, umeyama_alignment
from .baselines import constant_depth_baseline, constant_velocity_baseline, constant_velocity_snippets
from .benchmark import (POSE_MEASURES, TRAJECTORY_FORMATS, evaluate_trajectory, format_trajectory_result, read_trajectory,
                        sequence_pose_measures)
from .depth import (DELTA_BASE, DEPTH_CAP, DEPTH_CAP_GARG, DEPTH_METRICS, GARG_CROP, MIN_DEPTH, depth_error_image,
                    depth_errors, depth_eval_mask, evaluate_depth, garg_crop_box, resize_depth)
from .io import (kitti_columns, matrix_to_quaternion, quaternion_to_matrix, read_kitti_trajectory, read_kitti_trajectory_indexed,
                 read_tum_trajectory, write_kitti_trajectory, write_tum_trajectory)
from .pose import (ATE_COMPONENTS, ODOMETRY_LENGTHS, ODOMETRY_STEP, YAW_STD_MIN, absolute_trajectory_error, frame_yaws, odometry_errors,
                   ate_components, relative_pose_error, sequence_ate, snippet_ate, yaw_correlation,
                   yaw_errors)
from .smoothness import ground_plane_mask, laplacian_roughness, road_roughness
from .tables import PAPER_ATE_ROWS, PAPER_DEPTH_ROWS, format_ate_table, format_depth_table, format_pose_table
from .runner import (EVALUATION_TASKS, GT_SOURCES, PAPER_NOTE, DepthEvaluation, EvaluationReport, PoseEvaluation,
                     SequenceEvaluation, check_evaluation_options, depth_tables, evaluate_checkpoint,
                     evaluate_depth_task, evaluate_pose_task, evaluate_sequence, gt_depth, load_depth_split,
                     pose_tables, split_ground_truth, write_depth_files, write_pose_files)
from .trajectory import (ATE_SNIPPET_LENGTH, gt_snippet_positions, integrate_relative_poses, path_length,
                         relative_poses, snippet_poses_from_vectors, snippet_positions_from_vectors,
                         snippets_for_ate, snippets_from_trajectory, trajectory_from_snippets)

__all__ = [
    "MIN_DEPTH", "DEPTH_CAP", "DEPTH_CAP_GARG", "GARG_CROP", "DELTA_BASE", "DEPTH_METRICS", "ATE_SNIPPET_LENGTH",
    "ODOMETRY_LENGTHS", "ODOMETRY_STEP", "ALIGNMENTS", "TRAJECTORY_FORMATS",
    "depth_errors", "garg_crop_box", "depth_eval_mask", "resize_depth", "evaluate_depth",
    "depth_error_image", "ground_plane_mask", "laplacian_roughness", "road_roughness", "snippet_ate", "gt_snippet_positions", "snippets_from_trajectory",
    "snippets_for_ate", "sequence_ate", "ate_components", "ATE_COMPONENTS",
    "snippet_poses_from_vectors", "snippet_positions_from_vectors", "integrate_relative_poses",
    "relative_poses", "trajectory_from_snippets", "umeyama_alignment", "align_trajectory",
    "odometry_errors", "relative_pose_error", "absolute_trajectory_error", "frame_yaws", "yaw_errors", "yaw_correlation", "YAW_STD_MIN",
    "path_length", "matrix_to_quaternion", "quaternion_to_matrix", "write_kitti_trajectory", "read_kitti_trajectory",
    "read_kitti_trajectory_indexed", "kitti_columns", "write_tum_trajectory", "read_tum_trajectory", "read_trajectory",
    "evaluate_trajectory", "format_trajectory_result", "sequence_pose_measures", "POSE_MEASURES", "constant_depth_baseline",
    "constant_velocity_baseline", "constant_velocity_snippets", "format_depth_table",
    "format_ate_table", "format_pose_table", "PAPER_DEPTH_ROWS", "PAPER_ATE_ROWS",
    "evaluate_checkpoint", "EvaluationReport", "DepthEvaluation", "PoseEvaluation", "SequenceEvaluation",
    "load_depth_split", "split_ground_truth", "gt_depth", "evaluate_depth_task", "evaluate_sequence",
    "evaluate_pose_task", "depth_tables", "pose_tables", "write_depth_files", "write_pose_files",
    "check_evaluation_options", "PAPER_NOTE", "EVALUATION_TASKS", "GT_SOURCES",
]
