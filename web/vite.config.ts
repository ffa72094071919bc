import { defineConfig } from 'vite';

// The page is served by `imulab serve` from web/dist; `npm run dev` proxies the API to a running server.
export default defineConfig({
  base: '/',
  build: { outDir: 'dist', emptyOutDir: true, sourcemap: false, chunkSizeWarningLimit: 1000 },
  server: { proxy: { '/api': 'http://127.0.0.1:8080' } },
});
