// Rowpilot operator console: map or 3D view, mission panel with the field editor, survey wizard,
// field import, run replay, and an emergency stop on every screen.
import "./style.css";
import "uplot/dist/uPlot.min.css";
import { Console } from "./console";
import { FieldEditor } from "./fieldedit";
import { Importer } from "./importer";
import { Replay } from "./replay";
import { SurveyWizard } from "./survey";
import { contrast, errorColourOf, PALETTES } from "./theme";

const app = new Console();
const survey = new SurveyWizard(app);
const importer = new Importer(app);
const replay = new Replay(app);
const editor = new FieldEditor(app);

app.map.onPick = (x, y) => { if (app.tab === "survey") survey.pick(x, y); };
app.map.onClick = (x, y) => {
  if (app.tab === "mission") editor.click(x, y);
  else if (app.tab === "import") importer.click(x, y);
};
app.map.onDoubleClick = () => { if (app.tab === "mission") editor.doubleClick(); };
app.map.onDraw = () => editor.place();
app.onFieldShown = () => editor.abandon();
app.onTab = (tab) => {
  survey.render();
  editor.render();
  if (tab !== "import") importer.settle(null);
  if (tab === "survey") void app.act(() => survey.refreshList(survey.survey?.name));
  if (tab === "replay") void app.act(() => replay.list());
  else if (replay.run) void app.act(() => replay.close());
};
app.onFrame = (f) => {
  const p = f.pose;
  document.getElementById("survey-gnss")!.textContent = p?.lat != null && p.lon != null
    ? `${f.gps_quality} · ${p.lat.toFixed(8)}°, ${p.lon.toFixed(8)}°`
    : `${f.gps_quality ?? "no fix"} · no position`;
};
app.start();

// A test and debugging hook (read-only use).
(window as unknown as { rowpilot: unknown }).rowpilot = {
  app, survey, importer, editor, replay, plots: app.plots, series: app.series, theme: { PALETTES, contrast, errorColourOf },
};
