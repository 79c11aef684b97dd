// Mounts Foxglove Studio's App (studio-base) the way its own web shell does, with in-memory
// settings and one layout, and opens the recording named in the URL (?ds=remote-file&ds.url=...).
// The layout is replay/foxglove_layout.json (served as /layout.json), the one `harpia replay FILE
// --foxglove-layout OUT.json` writes for a user to import (Layouts -> Import from file).
/* global React, ReactDOM */
(function () {
  "use strict";
  const fox = self; // the UMD bundle spreads its exports on the global object

  class MemoryConfiguration {
    constructor(values) {
      this.values = new Map(Object.entries(values));
      this.listeners = new Map();
    }
    get(key) {
      return this.values.get(key);
    }
    async set(key, value) {
      this.values.set(key, value);
      for (const cb of this.listeners.get(key) ?? []) cb(value);
    }
    addChangeListener(key, cb) {
      if (!this.listeners.has(key)) this.listeners.set(key, new Set());
      this.listeners.get(key).add(cb);
    }
    removeChangeListener(key, cb) {
      this.listeners.get(key)?.delete(cb);
    }
  }

  // Holds the one layout this page ships; edits made in the viewer live until the page closes.
  class MemoryLayoutStorage {
    constructor(layouts) {
      this.layouts = new Map(layouts.map((l) => [l.id, l]));
    }
    async list() {
      return [...this.layouts.values()];
    }
    async get(_namespace, id) {
      return this.layouts.get(id);
    }
    async put(_namespace, layout) {
      this.layouts.set(layout.id, layout);
      return layout;
    }
    async delete(_namespace, id) {
      this.layouts.delete(id);
    }
    async importLayouts() {}
  }

  async function loadLayout() {
    const data = await (await fetch("/layout.json")).json();
    // The driver may set where the map looks (self.HARPIA_VIEW = {center: {lat, lon}, zoom}).
    const view = self.HARPIA_VIEW;
    const map = data.configById["map!harpia"];
    if (view && map) {
      if (view.center) map.center = view.center;
      if (view.zoom !== undefined) map.zoomLevel = view.zoom;
    }
    return {
      id: "harpia",
      name: "Harpia mission",
      permission: "CREATOR_WRITE",
      baseline: { data, savedAt: "2026-12-13T00:00:00.000Z" },
      working: undefined,
      syncInfo: undefined,
    };
  }
  localStorage.setItem("studio.profile-data", JSON.stringify({ currentLayoutId: "harpia" }));

  // Problems the viewer reports (schema it cannot parse, file it cannot read) end up here, where
  // the driver script reads them.
  self.harpiaErrors = [];
  fox.setReportErrorHandler((error) => self.harpiaErrors.push(String(error && error.message)));

  const appConfiguration = new MemoryConfiguration({
    colorScheme: "light",
    "telemetry.telemetryEnabled": false,
    "telemetry.crashReportingEnabled": false,
    "updates.enabled": false,
    hideSignInPrompt: true,
    "ui.open-dialog-startup": false,
    timezone: "UTC",
  });

  async function main() {
    const layout = await loadLayout();
    await fox.initI18n();
    const app = React.createElement(fox.App, {
      deepLinks: [window.location.href],
      appConfiguration,
      dataSources: [new fox.RemoteDataSourceFactory(), new fox.McapLocalDataSourceFactory()],
      layoutStorage: new MemoryLayoutStorage([layout]),
      extensionLoaders: [],
      enableLaunchPreferenceScreen: false,
      enableGlobalCss: true,
    });
    ReactDOM.render(app, document.getElementById("root"));
  }
  main().catch((error) => self.harpiaErrors.push(String(error && error.message)));
})();
