# MLflow tracking and model registry. Defaults: SQLite in the project's mlruns/, artifacts in mlruns/artifacts.
uri: null            # e.g. http://127.0.0.1:5000 or sqlite:////abs/path/mlflow.db; null = sqlite:///<project>/mlruns/mlflow.db
artifact_root: null  # null = next to the SQLite file (mlruns/artifacts) or the server's default
experiment: null     # null = pine-<stage>
