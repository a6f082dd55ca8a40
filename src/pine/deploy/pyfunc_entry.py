"""MLflow "models from code" entry point of the PINE pyfunc: MLflow copies this file into the model and runs
it at load time, so loading unpickles nothing; the model class is pine.deploy.pyfunc.PinePyfunc.
"""

from mlflow.models import set_model

from pine.deploy.pyfunc import PinePyfunc

set_model(PinePyfunc())
