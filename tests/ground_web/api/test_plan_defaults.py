"""The plan defaults have one definition: the API's, which the page is given."""

from __future__ import annotations

from html.parser import HTMLParser

from ground_web.api.app import STATIC_DIR
from ground_web.api.schemas import plan_defaults
from tests.ground_web.api.conftest import Ground, upload_fence


class _PlanForm(HTMLParser):
    """The values ``index.html`` itself gives the plan form's fields, by field name."""

    def __init__(self) -> None:
        super().__init__()
        self.in_form = False
        self.select: str | None = None
        self.values: dict[str, str | None] = {}

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        attr = dict(attrs)
        if tag == "form":
            self.in_form = attr.get("id") == "plan-form"
        elif self.in_form and tag == "input" and attr.get("name"):
            self.values[str(attr["name"])] = attr.get("value")
        elif self.in_form and tag == "select" and attr.get("name"):
            self.select = str(attr["name"])
            self.values[self.select] = None
        elif self.select is not None and tag == "option" and "selected" in attr:
            self.values[self.select] = attr.get("value")

    def handle_endtag(self, tag: str) -> None:
        if tag == "form":
            self.in_form = False
        elif tag == "select":
            self.select = None


def test_config_gives_the_defaults_a_plan_takes(ground: Ground) -> None:
    client = ground.client()
    defaults = client.get("/api/config").json()["plan_defaults"]
    assert defaults == plan_defaults()
    assert {"v_max_m_s": 8.0, "a_max_m_s2": 3.0, "altitude_m": 20.0}.items() <= defaults.items()
    # A plan that leaves every parameter out is made with exactly these.
    fence = upload_fence(client)
    response = client.post("/api/plans", json={"fence_id": fence["id"], "width_m": 20.0})
    assert response.status_code == 201, response.text
    params = response.json()["params"]
    assert {name: params[name] for name in defaults} == defaults


def test_the_page_keeps_no_plan_defaults_of_its_own() -> None:
    form = _PlanForm()
    form.feed((STATIC_DIR / "index.html").read_text(encoding="utf-8"))
    # "auto" is a choice of the Direction field; the bearing field holds a number for the other.
    page = {**form.values, "bearing_deg": form.values.get("direction_mode")}
    assert set(plan_defaults()) <= set(page)  # every default has a field to fill
    own = {name: page[name] for name in plan_defaults()}
    assert own == dict.fromkeys(plan_defaults()), "the page would disagree with the API"
