// Typed REST client for the Rowpilot server, built on openapi-fetch over the types that
// openapi-typescript generates from the server's OpenAPI schema (`npm run gen:api` writes
// frontend/openapi.json and ./schema.d.ts; never edit those by hand).
import createClient, { type Client, type MaybeOptionalInit, type Middleware } from "openapi-fetch";
// openapi-fetch's own type helpers (its pinned dependency; types only, nothing is bundled).
import type {
  ErrorResponse,
  HttpMethod,
  MediaType,
  PathsWithMethod,
  RequiredKeysOf,
  ResponseObjectMap,
  SuccessResponse,
} from "openapi-typescript-helpers";
import type { components, paths } from "./schema";

export type { components, paths } from "./schema";

// ---- Schema aliases ------------------------------------------------------------------------
// These come straight from the generated ./schema.d.ts (components["schemas"]); if the backend
// renames or drops a model, `npm run gen:api` followed by `tsc` flags every use. Any schema
// without an alias here is `Schema<"Name">`.
export type Schemas = components["schemas"];
export type Schema<K extends keyof Schemas> = Schemas[K];

// Request bodies.
/** How to capture a survey point (POST /api/surveys/{name}/points/{label}). */
export type Capture = Schemas["Capture"];
/** Joystick input (POST /api/control/drive). */
export type Drive = Schemas["Drive"];
/** An autonomous run to start (POST /api/runs). */
export type NewRun = Schemas["NewRun"];
/** A survey to start (POST /api/surveys). */
export type NewSurvey = Schemas["NewSurvey"];
/** The multipart body of POST /api/fields (see uploadField). */
export type FieldUpload = Schemas["Body_upload_field_api_fields_post"];
/** The form fields of POST /api/fields besides the files: name, feature, headland width, row bearing. */
export type FieldUploadOptions = Partial<Pick<FieldUpload, "name" | "feature" | "headland_width_m" | "row_bearing_deg">>;
/** An edit of a stored field (POST /api/fields/{id}/preview and /versions). */
export type FieldEdit = Schemas["FieldEdit"];

// Responses.
export type Health = Schemas["Health"];
export type FieldListItem = Schemas["FieldListItem"];
export type FieldDetail = Schemas["FieldDetail"];
export type FieldSummary = Schemas["FieldSummary"];
/** A field's frame and geometry in field-frame metres (feed lat0/lon0/x0/y0 to geo.FieldFrame). */
export type FieldFrameGeometry = Schemas["FieldFrameGeometry"];
export type FieldCreated = Schemas["FieldCreated"];
export type FieldVersionCreated = Schemas["FieldVersionCreated"];
export type FieldEditStart = Schemas["FieldEditStart"];
export type HeadlandLayoutInfo = Schemas["HeadlandLayoutInfo"];
export type GeoPoint = Schemas["GeoPoint"];
export type RobotGeometry = Schemas["RobotGeometry"];
export type Run = Schemas["Run"];
export type RunDetail = Schemas["RunDetail"];
export type RunStarted = Schemas["RunStarted"];
export type RunStatus = Schemas["RunStatus"];
export type RunEvent = Schemas["RunEvent"];
export type RunSettings = Schemas["RunSettings"];
export type Sample = Schemas["Sample"];
export type Survey = Schemas["SurveyView"];
export type SurveyPoint = Schemas["SurveyPointView"];
export type TelemetryFrame = Schemas["TelemetryFrame"];
export type EStopState = Schemas["EStopState"];
export type EStopResult = Schemas["EStopResult"];
/** Every error body the server answers (4xx): `{detail: string}`, as the schema documents. */
export type ApiErrorBody = Schemas["Error"];

/** The 422 of POST /api/fields: `detail`, and for a file of several fields none of which was
 * picked, the `choices` to pick one of with the form field `feature`. */
export type FieldImportError = Schemas["FieldImportError"];
export type FieldChoice = Schemas["FieldChoiceItem"];
export type FieldChoices = FieldImportError & { choices: FieldChoice[] };

/** Whether an error body is a FieldChoices (every choice with a number and an outline). */
export function isFieldChoices(body: unknown): body is FieldChoices {
  const choices = (body as { choices?: unknown } | null)?.choices;
  return Array.isArray(choices) && choices.length > 0 && choices.every((c) =>
    c && typeof c === "object" && typeof (c as FieldChoice).index === "number" && Array.isArray((c as FieldChoice).outline));
}

// ---- Client --------------------------------------------------------------------------------
// openapi-fetch 0.17 passes response types through its Readable<> helper, which widens tuples
// ([number, number] -> number[]; openapi-ts/openapi-typescript#2632), so `data` would no longer
// be assignable to the schema aliases above. This schema has no readOnly/writeOnly markers, so
// Readable<> does nothing else: ApiClient is openapi-fetch's client with the verb methods
// re-typed to answer the generated response types as they are. Same runtime object.

/** The outcome of one call to operation Op: its 2xx body, or its error body. */
export type ApiResult<Op> =
  ResponseObjectMap<Op> extends infer R extends Record<string | number, unknown>
    ? | { data: SuccessResponse<R, MediaType>; error?: never; response: Response }
      | { data?: never; error: ErrorResponse<R, MediaType>; response: Response }
    : never;

// As openapi-fetch's: the init argument is required exactly when the route needs params or a body.
type InitParam<Init> =
  RequiredKeysOf<Init> extends never
    ? [(Init & { [key: string]: unknown })?]
    : [Init & { [key: string]: unknown }];

type ApiMethod<M extends HttpMethod> = <
  P extends PathsWithMethod<paths, M>,
  Init extends MaybeOptionalInit<paths[P], M>,
>(
  url: P,
  ...init: InitParam<Init>
) => Promise<ApiResult<paths[P][M]>>;

type Verb = "GET" | "PUT" | "POST" | "DELETE" | "OPTIONS" | "HEAD" | "PATCH" | "TRACE";

export type ApiClient = Omit<Client<paths>, Verb> & {
  GET: ApiMethod<"get">;
  PUT: ApiMethod<"put">;
  POST: ApiMethod<"post">;
  DELETE: ApiMethod<"delete">;
  OPTIONS: ApiMethod<"options">;
  HEAD: ApiMethod<"head">;
  PATCH: ApiMethod<"patch">;
  TRACE: ApiMethod<"trace">;
};

/** Returns the operator token, or nothing to send the request without one. */
export type TokenGetter = () => string | null | undefined | Promise<string | null | undefined>;

// ---- Auth ----------------------------------------------------------------------------------

/** openapi-fetch middleware adding `Authorization: Bearer <token>` when the getter has a token. */
export function bearerAuth(getToken: TokenGetter): Middleware {
  return {
    async onRequest({ request }) {
      const token = (await getToken())?.trim();
      if (token) request.headers.set("Authorization", `Bearer ${token}`);
      return request;
    },
  };
}

export interface ApiClientOptions {
  /** Server root; "" (the default) is the page's own origin. */
  baseUrl?: string;
  /** Operator token source, read on every request. */
  token?: TokenGetter;
  /** Custom fetch (tests). */
  fetch?: (input: Request) => Promise<Response>;
}

/** A typed client for every route in the schema, e.g. `api.GET("/api/runs/{run_id}", ...)`. */
export function createApiClient(options: ApiClientOptions = {}): ApiClient {
  const client = createClient<paths>({
    baseUrl: options.baseUrl ?? "",
    ...(options.fetch ? { fetch: options.fetch } : {}),
  });
  if (options.token) client.use(bearerAuth(options.token));
  return client as unknown as ApiClient;
}

// ---- Errors --------------------------------------------------------------------------------

/** A non-2xx answer; `message` is the server's `detail` text. */
export class ApiError extends Error {
  readonly status: number;
  readonly body: unknown;
  constructor(message: string, status: number, body: unknown) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.body = body;
  }
}

/** The human-readable text of an error body: `{detail: string}`, FastAPI's list form, or text. */
export function errorDetail(body: unknown, response: Response): string {
  if (body && typeof body === "object" && "detail" in body) {
    const detail = (body as { detail: unknown }).detail;
    if (typeof detail === "string" && detail) return detail;
    if (Array.isArray(detail) && detail.length) {
      return detail
        .map((d) => {
          if (!d || typeof d !== "object") return String(d);
          const { loc, msg } = d as { loc?: unknown; msg?: unknown };
          const where = Array.isArray(loc) ? loc.join(".") : "";
          return where ? `${where}: ${String(msg)}` : String(msg);
        })
        .join("; ");
    }
  }
  if (typeof body === "string" && body.trim()) return body.trim();
  return `${response.status} ${response.statusText}`.trim();
}

type Result<D> = { data?: D; error?: unknown; response: Response };

/**
 * Await an openapi-fetch call and return its data, or throw an ApiError carrying the server's
 * `detail` text: `const run = await unwrap(api.GET("/api/runs/{run_id}", {params: ...}))`.
 * Bodyless successes (204) resolve to undefined.
 */
export async function unwrap<D>(call: Promise<Result<D>> | Result<D>): Promise<D> {
  const { data, error, response } = await call;
  if (!response.ok) throw new ApiError(errorDetail(error, response), response.status, error);
  return data as D;
}

// ---- Multipart -----------------------------------------------------------------------------

/** Anything file-like: a File (keeps its name) or a Blob with the name to send. */
export type UploadPart = File | { blob: Blob; filename: string };

/**
 * POST /api/fields: import a field from its files (a folder's files or one file, each sent as a
 * repeated `files` part) with an optional `name` (or the form fields `name`, `feature`,
 * `headland_width_m`, `row_bearing_deg`; unset or empty ones are not sent). Resolves to the new
 * field's summary; throws ApiError with the server's validation text (file and line) on 422,
 * its `body` a FieldChoices when the file holds several fields and none was picked.
 */
export async function uploadField(
  client: ApiClient,
  files: Iterable<UploadPart> | ArrayLike<UploadPart>,
  options?: string | FieldUploadOptions,
) {
  const form = new FormData();
  for (const part of Array.from(files)) {
    if (part instanceof File) form.append("files", part, part.name);
    else form.append("files", part.blob, part.filename);
  }
  const fields: FieldUploadOptions = typeof options === "string" ? { name: options } : (options ?? {});
  for (const [key, value] of Object.entries(fields)) {
    if (value != null && value !== "") form.append(key, String(value));
  }
  return unwrap(
    client.POST("/api/fields", {
      // The generated type says string[] (format: binary); the real body is the FormData below,
      // passed through untouched so fetch sets the multipart boundary itself.
      body: {} as FieldUpload,
      bodySerializer: () => form,
    }),
  );
}
