// Names for the generated schema types the console uses (see api/schema.d.ts, generated from
// the server's OpenAPI schema by `npm run gen:api`; never written by hand).
import type { components } from "./api/client";

type S = components["schemas"];
export type Frame = S["TelemetryFrame"];
/** The joystick command POST /api/drive takes. */
export type DriveCommand = S["Drive"];
export type SteeringMode = DriveCommand["steering_mode"];
export type FieldDetail = S["FieldDetail"];
export type FirstTurn = S["FirstTurnPlan"];
export type RouteCheck = S["RouteCheck"];
export type RouteStretch = S["RouteStretch"];
export type RobotGeometry = S["RobotGeometry"];
export type Survey = S["SurveyView"];
/** A survey point's label: P1–P8, A–D. */
export type SurveyLabel = NonNullable<Survey["next"]>;
export type RunInfo = S["Run"];
export type Sample = S["Sample"];
export type RunEvent = S["RunEvent"];
export type Coverage = S["Coverage"];
export type FieldCoverage = S["FieldCoverage"];
