import { defineConfig } from "vite";

// The console is built into frontend/dist, which `rowpilot serve` serves at /.
export default defineConfig({
  root: "frontend",
  build: { outDir: "dist", emptyOutDir: true },
});
