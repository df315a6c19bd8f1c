import pytest

MODES = ["residual", "reflex", "stimulation"]


@pytest.fixture(params=MODES)
def action_mode(request):
    return request.param
