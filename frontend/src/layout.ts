// The console's layouts and theme. Three layouts, by the window's width (style.css): a phone
// in portrait (the map full screen, the panel a sheet that slides up over it, the emergency
// stop in a bar along the bottom edge, under the thumb), a tablet (map and panel side by side)
// and a desktop. Here: the sheet's handle, the map's legend and layer list folded away where
// they would cover the map, and the day / night switch.
import { applyTheme, storedTheme, type MapPalette, type ThemeName } from "./theme";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;

/** The phone layout's media query (style.css has the same widths). */
export const PHONE = "(max-width: 720px)";
/** Wide enough that the legend and the layer list stay open over the map, as on a desktop. */
const ROOMY = "(min-width: 1200px)";
/** What is folded over the map where space is short. */
const FOLDED = ["legend", "layers"];

export class Layout {
  /** Called with the new theme's map palette when the operator switches it. */
  onTheme: (p: MapPalette) => void = () => {};
  theme: ThemeName;

  constructor() {
    this.theme = storedTheme();
    applyTheme(this.theme, false);
    const button = $<HTMLButtonElement>("theme");
    this.showThemeButton(button);
    button.addEventListener("click", () => {
      this.theme = this.theme === "day" ? "night" : "day";
      this.onTheme(applyTheme(this.theme));
      this.showThemeButton(button);
    });
    $("sheet-handle").addEventListener("click", () => this.openSheet(!document.body.classList.contains("sheet-open")));
    const roomy = matchMedia(ROOMY);
    const fold = () => { for (const id of FOLDED) $<HTMLDetailsElement>(id).open = roomy.matches; };
    fold();
    roomy.addEventListener("change", fold);
    // On a phone one thing at a time lies over the map: the legend or layer list, or the sheet.
    for (const id of FOLDED) {
      $<HTMLDetailsElement>(id).addEventListener("toggle", (e) => {
        if ((e.target as HTMLDetailsElement).open && this.phone) this.openSheet(false);
      });
    }
  }

  get phone(): boolean { return matchMedia(PHONE).matches; }

  /** Open or close the phone layout's sheet (elsewhere the panel is always open). */
  openSheet(open: boolean) {
    // Folded, the sheet shows its handle and tabs: back to the top of its content first.
    if (!open) $("panel").scrollTop = 0;
    document.body.classList.toggle("sheet-open", open);
    if (open && this.phone) for (const id of FOLDED) $<HTMLDetailsElement>(id).open = false;
    const handle = $("sheet-handle");
    handle.setAttribute("aria-expanded", String(open));
    handle.textContent = open ? "▾ show the map" : "▴ show the panel";
  }

  private showThemeButton(b: HTMLButtonElement) {
    // The button names the theme it switches to.
    b.textContent = this.theme === "day" ? "☾ night" : "☀ day";
    b.title = this.theme === "day" ? "switch to the night theme (dark)" : "switch to the day theme (high contrast, for sunlight)";
  }
}
