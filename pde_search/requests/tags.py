"""The tags of the request unions (pydantic discriminators), which FastAPI also puts into error
locations (``body.<tag>.field``); :mod:`pde_search.requests.request_errors` strips them. Constants only, so that
the CLI's validation imports no more than the plan schema."""

PRESET_TAG, CUSTOM_TAG = "PresetPlanRequest", "CustomPlanRequest"
SEARCH_PRESET_TAG, SEARCH_CUSTOM_TAG = "PresetSearchRequest", "CustomSearchRequest"
