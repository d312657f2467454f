// Live joint-angle strip charts (uPlot): the last 10 s of the chosen DoF against device time.
import uPlot from '../vendor/uPlot.esm.js';

const WINDOW_S = 10;
const COLOURS = ['#0072b2', '#d55e00', '#009e73', '#cc79a7', '#e69f00', '#56b4e9'];

// Keeps a chart as wide as its container (a narrowed window, a column that moved): returns
// the observer, to disconnect with the chart.
function fitWidth(container, plotOf) {
  const observer = new ResizeObserver(() => {
    const plot = plotOf();
    const width = container.clientWidth;
    if (plot && width > 0 && width !== plot.width) plot.setSize({ width, height: plot.height });
  });
  observer.observe(container);
  return observer;
}

export class StripChart {
  constructor(container) {
    this.container = container;
    this.plot = null;
    this.dofs = [];
    this.observer = fitWidth(container, () => this.plot);
  }

  // Starts over with these DoF names.
  reset(dofs) {
    this.dofs = dofs;
    this.data = [[], ...dofs.map(() => [])];
    if (this.plot) this.plot.destroy();
    this.plot = new uPlot({
      width: this.container.clientWidth || 500,
      height: 220,
      scales: { x: { time: false } },
      axes: [{ label: 'device time (s)' }, { label: 'angle (deg)' }],
      series: [{ label: 't (s)' }, ...dofs.map((d, i) => ({ label: d, stroke: COLOURS[i % COLOURS.length], width: 2 }))],
    }, this.data, this.container);
  }

  push(t, dofDeg) {
    if (!this.plot) return;
    this.data[0].push(t);
    this.dofs.forEach((d, i) => this.data[i + 1].push(dofDeg[d] ?? null));
    while (this.data[0].length > 1 && this.data[0][0] < t - WINDOW_S) this.data.forEach((s) => s.shift());
    if (this.data[0].length > 1 && t < this.data[0][this.data[0].length - 2]) this.reset(this.dofs);  // a new trial's clock
    this.plot.setData(this.data);
  }

  dispose() {
    this.observer.disconnect();
    this.plot?.destroy();
  }
}

// A whole trial's joint angles against time, with a cursor that follows the replay.
export class TrialChart {
  constructor(container, t, dofDeg, dofs) {
    this.plot = new uPlot({
      width: container.clientWidth || 500,
      height: 240,
      scales: { x: { time: false } },
      cursor: { drag: { x: false, y: false } },
      axes: [{ label: 'time (s)' }, { label: 'angle (deg)' }],
      series: [{ label: 't (s)' }, ...dofs.map((d, i) => ({ label: d, stroke: COLOURS[i % COLOURS.length], width: 2 }))],
    }, [t, ...dofs.map((d) => dofDeg[d])], container);
    this.observer = fitWidth(container, () => this.plot);
  }

  mark(t) {
    this.plot.setCursor({ left: this.plot.valToPos(t, 'x'), top: 10 });
  }

  destroy() {
    this.observer.disconnect();
    this.plot.destroy();
  }
}
