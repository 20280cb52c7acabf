"""Live widgets made static: an explorer's final state as HTML, its figure as a PNG."""

from __future__ import annotations

import html

from .notebooks import WIDGET_STATE, WIDGET_VIEW, join_text

__all__ = ["WIDGET_NOTE_CLASS", "staticize_widgets"]

WIDGET_NOTE_CLASS = "fp-widget-note"


def _fmt_value(value, spec: str | None) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return html.escape(str(value))
    if spec:
        try:
            return html.escape(format(value, spec.lstrip("~")))
        except (ValueError, TypeError):
            pass
    return html.escape(f"{value:.6g}" if isinstance(value, float) else str(value))


class _StaticWidgets:
    """Static HTML for a widget tree, from the widget state nbclient recorded."""

    def __init__(self, state: dict, snapshots: dict[str, str]):
        self.state = state
        self.snapshots = snapshots

    def render(self, model_id: str, depth: int = 0) -> str | None:
        model = self.state.get(model_id)
        if model is None or depth > 20:
            return None
        name = model.get("model_name", "")
        s = model.get("state", {})
        classes = " ".join(html.escape(c) for c in s.get("_dom_classes", []))
        desc = s.get("description") or ""
        label = f'<span class="fp-static-label">{html.escape(desc)}</span> ' if desc else ""
        if name == "MPLCanvasModel":
            return self._canvas(model_id, s)
        if "children" in s:
            kids = [self.render(_ref(c), depth + 1) for c in s["children"]]
            kind = "fp-static-hbox" if name == "HBoxModel" else "fp-static-vbox"
            inner = "".join(f"<div>{k}</div>" for k in kids if k)
            return f'<div class="{kind} {classes}">{inner}</div>'
        if name in ("HTMLModel", "HTMLMathModel"):
            return f'<div class="fp-static-html {classes}">{label}{s.get("value", "")}</div>'
        if name == "LabelModel":
            return f'<div class="fp-static-html {classes}">{html.escape(str(s.get("value", "")))}</div>'
        if name == "OutputModel":
            return self._outputs(s.get("outputs", []), depth)
        if name == "ButtonModel":
            return f'<span class="fp-static-control {classes}">[{html.escape(desc)}]</span>'
        if "_options_labels" in s and "index" in s:
            labels, index = s["_options_labels"], s["index"]
            if isinstance(index, int) and 0 <= index < len(labels):
                value = html.escape(str(labels[index]))
            elif isinstance(index, list | tuple):
                value = html.escape(", ".join(str(labels[i]) for i in index))
            else:
                value = ""
            return f'<span class="fp-static-control {classes}">{label}{value}</span>'
        if "value" in s:
            value = s["value"]
            if isinstance(value, list) and len(value) == 2:
                text = " – ".join(_fmt_value(v, s.get("readout_format")) for v in value)
            else:
                text = _fmt_value(value, s.get("readout_format"))
            return f'<span class="fp-static-control {classes}">{label}<b>{text}</b></span>'
        return None

    def _canvas(self, model_id: str, s: dict) -> str:
        png = self.snapshots.get(model_id)
        if png is None and isinstance(s.get("_data_url"), str):
            png = s["_data_url"].split("base64,", 1)[-1]
        if not png:
            return '<div class="fp-static-missing">(figure not available)</div>'
        alt = html.escape(s.get("_figure_label") or "figure")
        width = ""
        size = s.get("_size")
        if isinstance(size, list | tuple) and len(size) == 2 and size[0]:
            width = f' width="{int(size[0])}"'
        return (
            f'<img class="fp-static-figure" alt="{alt}"{width} src="data:image/png;base64,{png}">'
        )

    def _outputs(self, outputs: list, depth: int) -> str:
        parts = []
        for out in outputs:
            data = out.get("data", {})
            if WIDGET_VIEW in data:
                parts.append(self.render(data[WIDGET_VIEW].get("model_id", ""), depth + 1) or "")
            elif "image/png" in data:
                parts.append(f'<img alt="output" src="data:image/png;base64,{data["image/png"]}">')
            elif "text/html" in data:
                parts.append(join_text(data["text/html"]))
            elif "text/plain" in data:
                parts.append(f"<pre>{html.escape(join_text(data['text/plain']))}</pre>")
            elif out.get("output_type") == "stream":
                parts.append(f"<pre>{html.escape(join_text(out.get('text', '')))}</pre>")
        return '<div class="fp-static-output">' + "".join(parts) + "</div>"


def _ref(child) -> str:
    return child[len("IPY_MODEL_") :] if isinstance(child, str) else ""


def _widget_note(notebook_hint: str) -> str:
    return (
        f'<p class="{WIDGET_NOTE_CLASS}">Live widget, shown as a static snapshot of its state at the '
        "end of the run. The sliders (and the figure's zoom and pan) need JupyterLab: "
        f"<code>{html.escape(notebook_hint)}</code></p>"
    )


def staticize_widgets(nb, snapshots: dict[str, str], notebook_hint: str) -> None:
    """Replace every widget output of ``nb`` by static HTML, in place, and drop the widget state.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        An executed notebook with its widget state (``nb.metadata.widgets``); changed in place.
    snapshots : dict of str to str
        The PNG (base64) of each ipympl canvas by widget model id, drawn at the end of the run
        (:func:`forcepos.report.execute_notebook`).
    notebook_hint : str
        How to open the notebook live, shown in the note above each snapshot, e.g.
        ``jupyter lab notebooks/02_position_design.ipynb``.
    """
    state = nb.metadata.get("widgets", {}).get(WIDGET_STATE, {}).get("state", {})
    static = _StaticWidgets(state, snapshots)
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data")
            if not data or WIDGET_VIEW not in data:
                continue
            body = static.render(data[WIDGET_VIEW].get("model_id", ""))
            if body is None and "image/png" in data:
                body = f'<img alt="figure" src="data:image/png;base64,{data["image/png"]}">'
            if body is None:
                body = f"<pre>{html.escape(join_text(data.get('text/plain', 'widget')))}</pre>"
            out["data"] = {
                "text/html": f'<div class="fp-widget-static">{_widget_note(notebook_hint)}{body}</div>',
                "text/plain": data.get("text/plain", ""),
            }
            out["metadata"] = {}
    nb.metadata.pop("widgets", None)
