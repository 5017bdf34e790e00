// The workbench's panels, in the grid's reading order (three columns, as
// many rows as the list needs). Each is its module's `panel`, the contract
// {id, install(hooks), draw()}: its section's id (the section is in
// index.html), what sets it up (given the entry's hooks, what it may ask of
// the rest of the page) and what redraws it (none: nothing to redraw when
// its size or the layers change). app.js installs and redraws them from this
// list and alone says what redraws what; layout.js lays the grid out from it.
// A new panel: its module, its section, and one line here.
import { panel as overhead } from "./overhead.js";
import { panel as map } from "./map.js";
import { panel as rmse } from "./report.js";
import { panel as rov } from "./rov.js";
import { panel as plots } from "./plots.js";
import { panel as labels } from "./labels.js";

export const PANELS = [overhead, map, rmse, rov, plots, labels];
