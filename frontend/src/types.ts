// The shapes of the API documents the dashboard reads (subsets of the OpenAPI schemas).

export type Role = "viewer" | "operator" | "admin";
export interface Me {
  tenant: string;
  role: Role;
  open_mode: boolean;
}

export interface FieldError {
  pointer: string;
  detail: string;
}
export interface Problem {
  type: string;
  title: string;
  status: number;
  detail?: string;
  errors?: FieldError[];
}

export interface Trial {
  fleet_size: number;
  composition: number[] | null;
  cost: number | null;
  outcome: string;
  reason: string;
  completion_epochs: number | null;
  completion_s: number | null;
  completion_lower_bound_epochs: number | null;
  solve_time_s: number;
}

export interface BestSoFar {
  fleet_size: number;
  fleet_size_lower_bound: number;
  completion_epochs: number;
  completion_s: number;
  completion_lower_bound_epochs: number | null;
}

export type MissionStatus = "queued" | "running" | "canceling" | "succeeded" | "failed" | "canceled";
export const FINISHED: MissionStatus[] = ["succeeded", "failed", "canceled"];

export interface Mission {
  id: string;
  name: string;
  status: MissionStatus;
  profile: string;
  parent_id: string | null;
  study_id?: string | null;
  study_index?: number | null;
  progress: {
    trying_fleet_size: number | null;
    trials_finished: number;
    trials: Trial[];
    best: BestSoFar | null;
  };
  attempt: number;
  created_at: string;
  started_at: string | null;
  finished_at: string | null;
  error: Problem | null;
  result: {
    status: string;
    feasible: boolean;
    fleet_size: number | null;
    completion_s: number | null;
    explored_fraction: number;
    optimal: boolean;
  } | null;
}
export interface MissionPage {
  items: Mission[];
  next_cursor: string | null;
}

export interface PathPoint {
  instant: number;
  time_s: number;
  col: number;
  row: number;
  x_m: number;
  y_m: number;
}
export interface RobotPlan {
  robot_id: number;
  profile: string | null;
  launch_point?: string | null;
  path: PathPoint[];
  battery_j: number[];
  energy_used_j: number;
  cells_explored: number;
}
export interface ProfileDoc {
  name: string;
  description?: string | null;
  rx_w: number;
  tx_w: number;
  sensing_w: number;
  idle_w: number;
  motion_w_at_mps: [number, number][];
  battery_j: number;
  max_speed_mps: number;
  read_only?: boolean;
}
export interface CompositionEntry {
  profile: string;
  count: number;
  available: number;
  cost_each: number;
}
export interface LaunchPointPlan {
  name: string;
  col: number;
  row: number;
  x_m: number;
  y_m: number;
  max_robots: number | null;
  robots: number;
}
/** Why no fleet within TFS meets ERR within TRT, and what would (Plan.infeasibility). */
export interface Infeasibility {
  binding_resource: "time" | "energy" | "reach";
  binding_resource_proven: boolean;
  binding_reason: string;
  shortest_trt_s: number | null;
  shortest_trt_lower_bound_s: number | null;
  shortest_trt_proven: boolean;
  shortest_trt_completion_s: number | null;
  no_trt_suffices: boolean;
  largest_err: number;
  largest_err_upper_bound: number;
  largest_err_proven: boolean;
  trt_search_limit_s?: number | null;
}
/** Until when a robot draws its fixed power (P_RX + P_idle): "trt" the paper's eq. 8 (to the
 * last instant of TRT), "completion" (recalled once the target is met), "last_move" (each robot
 * powered down after its own last move). */
export type EnergyHorizon = "trt" | "completion" | "last_move";
export interface Plan {
  scenario_name: string;
  status: string;
  feasible: boolean;
  fleet_size: number | null;
  fleet_size_proven_minimal: boolean;
  optimal: boolean;
  total_fleet_size: number;
  profiles: ProfileDoc[];
  objective?: "robots" | "cost";
  composition?: CompositionEntry[] | null;
  total_cost?: number | null;
  launch_points?: LaunchPointPlan[] | null;
  infeasibility?: Infeasibility | null;
  grid: { cols: number; rows: number; cell_size_m: number; free_cells: number; required_cells: number; instants: number; epoch_s: number; horizon_s: number };
  exploration_rate: number;
  target_response_time_s: number;
  /** Until when the batteries pay the fixed draw (the scenario's energy_horizon; "trt" when absent). */
  energy_horizon?: EnergyHorizon;
  completion_epochs: number | null;
  completion_s: number | null;
  explored_fraction: number;
  timeline: { instant: number; time_s: number; explored_cells: number; explored_fraction: number }[];
  robots: RobotPlan[];
  trials: Trial[];
  message: string;
  scenario: Record<string, unknown> | null;
  replan: { elapsed_s: number } | null;
}

export type Position = [number, number];
export type Ring = Position[];
export interface PlanMap {
  frame: "local" | "lonlat";
  georeferenced: boolean;
  cell_size_m: number;
  cols: number;
  rows: number;
  instants: number;
  times_s: number[];
  area: Ring[][];
  obstacles: Ring[][];
  cells: [number, number, number | null][];
  corners: Position[] | null;
  sites: { kind: "start" | "launch_point"; name: string | null; position: Position }[];
  robots: { robot_id: number; profile: string | null; positions: Position[] }[];
}

export type StudyStatus = "queued" | "running" | "canceling" | "succeeded" | "canceled";
export interface StudyProgress {
  total: number;
  finished: number;
  succeeded: number;
  failed: number;
  canceled: number;
  running: number;
  queued: number;
}
export interface StudyLinks {
  self: string;
  cancel: string;
  missions: string;
  figures: Record<string, { svg: string; png: string }>;
}
export interface StudySummary {
  id: string;
  name: string;
  status: StudyStatus;
  progress: StudyProgress;
  created_at: string;
  canceled_at: string | null;
  finished_at: string | null;
  links: StudyLinks;
}
export interface StudyPage {
  items: StudySummary[];
  next_cursor: string | null;
}
export interface CurveValue {
  instant: number;
  time_s: number;
  explored_cells: number;
  explored_percent: number;
  upper_bound_cells: number;
  upper_bound_percent: number;
}
export interface StudyCurve {
  fleet_size: number;
  profile: string;
  proven: boolean;
  time_limit_reached: boolean;
  message: string;
  values: CurveValue[];
}
export interface StudyRow {
  index: number;
  parameters: Record<string, unknown>;
  profile: string;
  status: MissionStatus;
  plan_status: string | null;
  feasible: boolean | null;
  fleet_size: number | null;
  fleet_size_proven_minimal: boolean | null;
  fleet_size_lower_bound: number | null;
  exploration_rate: number | null;
  completion_s: number | null;
  explored_percent: number | null;
  time_limit_reached: boolean | null;
  error: { title: string; detail: string } | null;
  curves: StudyCurve[] | null;
  mission_id: string;
  mission: string;
}
export interface Study extends StudySummary {
  parameters: string[];
  curve_fleet_sizes: number[] | null;
  table: StudyRow[];
  figures: string[];
}

/** Executions (issue 21): the plan followed in the field, robots' reports, alerts. */
export type RobotState = "exploring" | "returning" | "idle" | "lost" | "error";
export interface TrackedPosition {
  col: number;
  row: number;
  x_m: number;
  y_m: number;
  on_obstacle: boolean | null;
}
export interface RobotNow {
  robot_id: number;
  state: RobotState | null;
  last_seq: number | null;
  last_report_t_s: number | null;
  last_report_age_s: number | null;
  planned: TrackedPosition | null;
  actual: TrackedPosition | null;
  behind_epochs: number | null;
  battery_j: number | null;
  battery_planned_j: number | null;
  drain_w: number | null;
  battery_at_path_end_j: number | null;
  path_end_s: number | null;
}
export interface ExecutionNow {
  now_s: number;
  robots: RobotNow[];
  explored_cells: number;
  explored_fraction: number;
  planned_explored_fraction: number;
  required_cells: number;
  target_met_s: number | null;
  projected_completion_s: number | null;
  target_response_time_s: number;
}
export interface Alert {
  id: number;
  kind: string;
  robot_id: number | null;
  t_s: number;
  time: string;
  raised_at: string;
  reason: string;
  breaks_plan: boolean;
  acknowledged_at: string | null;
  acknowledged_by: string | null;
}
export interface ExecutionSummary {
  id: string;
  mission_id: string;
  plan_mission_id: string;
  status: "active" | "ended";
  started_at: string;
  time_scale: number;
  ended_at: string | null;
  created_at: string;
  report_count: number;
  last_report_at: string | null;
  adopted: { mission_id: string; adopted_at: string; t_s: number }[];
  links: { self: string; mission: string; plan: string; reports: string; trails_geojson: string; trails_csv: string; replan: string };
}
export interface Execution extends ExecutionSummary {
  now: ExecutionNow;
  alerts: Alert[];
  replan_suggested: boolean;
  replan_reasons: string[];
}
export interface Report {
  robot_id: number;
  seq: number;
  t_s: number;
  time: string;
  x_m: number;
  y_m: number;
  col: number;
  row: number;
  on_obstacle: boolean;
  battery_j: number;
  state: RobotState;
  explored_cells: [number, number][] | null;
  received_at: string;
}
