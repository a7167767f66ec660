// Field import by drag and drop (or a file picker): one GeoJSON, KML or ISO 11783 TASKDATA
// file, or the plain-text folder's files together. Each drop is one upload; the server's
// validation message (file and line or feature) is shown next to the file names.
import { uploadField } from "./api/client";
import type { Console } from "./console";
import { escapeHtml } from "./console";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
const FOLDER_FILES = new Set(["field.txt", "headland1.txt", "headland2.txt", "path.txt", "field.toml"]);

export class Importer {
  constructor(private app: Console) {
    const zone = $("dropzone");
    zone.addEventListener("dragover", (e) => { e.preventDefault(); zone.classList.add("over"); });
    zone.addEventListener("dragleave", () => zone.classList.remove("over"));
    zone.addEventListener("drop", (e) => {
      e.preventDefault(); zone.classList.remove("over");
      const files = Array.from(e.dataTransfer?.files ?? []);
      if (files.length) void this.upload(files);
    });
    $<HTMLInputElement>("import-files").addEventListener("change", (e) => {
      const input = e.target as HTMLInputElement;
      const files = Array.from(input.files ?? []);
      input.value = "";
      if (files.length) void this.upload(files);
    });
  }

  /** Upload one set of files; the plain-text folder's files go together, others one by one. */
  async upload(files: File[]) {
    const folder = files.filter((f) => FOLDER_FILES.has(f.name));
    const single = files.filter((f) => !FOLDER_FILES.has(f.name));
    const groups = [...(folder.length ? [folder] : []), ...single.map((f) => [f])];
    const name = $<HTMLInputElement>("import-name").value.trim() || undefined;
    for (const group of groups) {
      const li = document.createElement("li");
      li.innerHTML = `<span class="files">${group.map((f) => escapeHtml(f.name)).join(", ")}</span> <span class="result">uploading…</span>`;
      $("import-log").prepend(li);
      const result = li.querySelector<HTMLElement>(".result")!;
      try {
        const r = await uploadField(this.app.api, group, name);
        result.textContent = `imported as field ${r.name} (id ${r.id}, ${r.passes} passes)`;
        li.className = "ok";
        await this.app.loadFields(r.id);
      } catch (e) {
        result.textContent = (e as Error).message;
        li.className = "bad";
      }
    }
  }
}
